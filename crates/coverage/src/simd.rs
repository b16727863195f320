//! Runtime dispatch of the node loops to AVX2 and FMA, and the cache hint of the swarm
//! pass.
//!
//! The loops of [`crate::nodes`] and of the density's `sample_lanes` are written
//! branch-free over fixed chunks so that the compiler vectorizes them. The baseline
//! x86-64 target only has SSE2 (two lanes); when the CPU has AVX2 (four lanes) and FMA
//! the same code, compiled a second time with those features enabled, is run instead.
//! Rust never contracts a·b + c into an FMA on its own: the loops ask for one where they
//! want it ([`f64::mul_add`]: their polynomials, dot products and node placement; the
//! hottest loop's arithmetic instructions fell by a fifth, and a D1 evaluation of 10,000
//! cells by ~4 %). An FMA is exactly rounded wherever it is computed (one instruction
//! here, a function on the baseline, which is slow there but rare: every x86-64 CPU since
//! 2013 has AVX2 and FMA, and aarch64 has FMA in its base) and the sums have a fixed
//! order, so both versions give the same bits.

/// A piece of node work to compile twice. `run` must be `#[inline(always)]`, so that it
/// (and everything it inlines) is compiled inside [`vectorized`]'s AVX2 function.
pub(crate) trait NodeWork {
    type Output;
    fn run(self) -> Self::Output;
}

/// Runs `work`, compiled for AVX2 and FMA when this CPU has both.
#[inline(always)]
pub(crate) fn vectorized<W: NodeWork>(work: W) -> W::Output {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
        // SAFETY: `with_avx2` only requires AVX2 and FMA, which the CPU was just found
        // to have.
        #[allow(unsafe_code)]
        return unsafe { with_avx2(work) };
    }
    work.run()
}

/// `work.run()` with AVX2 and FMA enabled for everything inlined into it.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn with_avx2<W: NodeWork>(work: W) -> W::Output {
    work.run()
}

/// Asks the cache for the 64-byte line at `ptr`, ahead of its use.
#[inline(always)]
pub(crate) fn prefetch<T>(ptr: *const T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch is a hint: it never faults and changes no memory, whatever the
    // address (SSE, which it needs, is in the x86-64 baseline).
    #[allow(unsafe_code)]
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(ptr.cast());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = ptr;
}

/// [`prefetch`] of the first `lines` 64-byte lines of `items`' buffer (within its
/// capacity; none for an unallocated one).
#[inline(always)]
pub(crate) fn prefetch_lines<T>(items: &Vec<T>, lines: usize) {
    let bytes = items.capacity() * std::mem::size_of::<T>();
    prefetch_bytes(items.as_ptr().cast(), bytes.min(64 * lines));
}

/// [`prefetch`] of every 64-byte line of `value` itself (not what it points to).
#[inline(always)]
pub(crate) fn prefetch_value<T>(value: &T) {
    prefetch_bytes((value as *const T).cast(), std::mem::size_of::<T>());
}

/// [`prefetch`] of the lines that hold `bytes` bytes from `base`.
#[inline(always)]
fn prefetch_bytes(base: *const u8, bytes: usize) {
    for line in 0..bytes.div_ceil(64) {
        prefetch(base.wrapping_add(64 * line));
    }
}
