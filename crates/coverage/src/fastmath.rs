//! `atan2` and `exp` for the quadrature's inner loop.
//!
//! Every quadrature point needs its geodesic distance to each hot spot,
//! atan2(‖u×c‖, u·c), and the Gaussian's exp. glibc's `atan2` was a fifth of a whole
//! swarm step (perf, N = 10,000), and `exp` with its error-handling wrapper ~90
//! instructions. These are Cephes' (S. Moshier) `atan` — reduction to |x| ≤ 0.66 and a
//! (4, 5) rational — and `exp` — e^x = 2^k e^r, |r| ≤ ln2/2, and a (2, 3) Padé form —
//! both within 2 ulp of the library (tested below).
//!
//! The node loops take the fused forms (`FUSED`: each a·b + c of the polynomials one
//! fused multiply-add, [`f64::mul_add`]). They run compiled for AVX2 and FMA
//! (`crate::simd`), where that is one instruction; the baseline build, which has no
//! FMA, calls a function for each and gets the same bits (an FMA is exactly rounded).
//! Code outside the node loops ([`angle_of`], [`exp`]) takes the plain forms, which
//! compile to plain arithmetic on every target.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

const P: [f64; 5] = [
    -8.750_608_600_031_904e-1,
    -1.615_753_718_733_365e1,
    -7.500_855_792_314_705e1,
    -1.228_866_684_490_136e2,
    -6.485_021_904_942_025e1,
];
const Q: [f64; 5] = [
    2.485_846_490_142_306e1,
    1.650_270_098_316_988_5e2,
    4.328_810_604_912_903e2,
    4.853_903_996_359_137e2,
    1.945_506_571_482_614e2,
];
/// π/2 − fl(π/2), restored after the reduction.
const MOREBITS: f64 = 6.123_233_995_736_766e-17;

/// a·b + c, as one fused multiply-add when `FUSED`.
#[inline(always)]
fn madd<const FUSED: bool>(a: f64, b: f64, c: f64) -> f64 {
    if FUSED { a.mul_add(b, c) } else { a * b + c }
}

/// x·x' + (y·y' + z·z') with two fused multiply-adds: the order that every node loop
/// and its scalar reference share, so that both give the same bits.
#[inline(always)]
pub(crate) fn dot3((ax, ay, az): (f64, f64, f64), (bx, by, bz): (f64, f64, f64)) -> f64 {
    ax.mul_add(bx, ay.mul_add(by, az * bz))
}

/// 1/‖v‖ by [`dot3`], one square root and one division: how every node placement (in
/// lanes and in its scalar reference) projects a point onto the sphere.
#[inline(always)]
pub(crate) fn inv_norm(v: (f64, f64, f64)) -> f64 {
    dot3(v, v).sqrt().recip()
}

/// atan(num/den) for 0 ≤ num ≤ den (both reductions computed and one selected: no branch, so
/// loops over nodes vectorize).
#[inline(always)]
fn atan_ratio<const FUSED: bool>(num: f64, den: f64) -> f64 {
    let reduce = num > 0.66 * den;
    let base = if reduce { FRAC_PI_4 } else { 0.0 };
    let extra = if reduce { 0.5 * MOREBITS } else { 0.0 };
    // atan(x) = π/4 + atan((x − 1)/(x + 1)) with x = num/den, as one division
    // (num − den is exact there: num > den/2)
    let (num, den) = if reduce { (num - den, num + den) } else { (num, den) };
    let x = num / den;
    let z = x * x;
    let m = madd::<FUSED>;
    let p = m(m(m(m(P[0], z, P[1]), z, P[2]), z, P[3]), z, P[4]);
    let q = m(m(m(m(z + Q[0], z, Q[1]), z, Q[2]), z, Q[3]), z, Q[4]);
    base + (x * (z * p / q) + x + extra)
}

/// The angle θ ∈ [0, π] with sin θ ∝ `sin` ≥ 0 and cos θ ∝ `cos` (atan2(sin, cos)).
#[inline]
pub fn angle_of(sin: f64, cos: f64) -> f64 {
    if !(sin >= 0.0 && sin.is_finite() && cos.is_finite()) {
        return sin.atan2(cos); // NaN, infinities and the lower half-plane: the slow path
    }
    if sin == 0.0 && cos == 0.0 {
        return if cos.is_sign_negative() { PI } else { 0.0 };
    }
    angle_of_norm_with::<false>(sin, cos)
}

/// [`angle_of`] for finite `sin` ≥ 0 (a norm) and `cos`, not both zero, without a
/// branch (selects only), for the vectorized node loops (fused). NaN in, NaN out.
#[inline(always)]
pub fn angle_of_norm(sin: f64, cos: f64) -> f64 {
    angle_of_norm_with::<true>(sin, cos)
}

#[inline(always)]
fn angle_of_norm_with<const FUSED: bool>(sin: f64, cos: f64) -> f64 {
    let a = cos.abs();
    let swap = sin > a;
    let (num, den) = if swap { (a, sin) } else { (sin, a) };
    // not `max`, which would turn a NaN into MIN_POSITIVE
    let den = if den < f64::MIN_POSITIVE { f64::MIN_POSITIVE } else { den };
    let t = atan_ratio::<FUSED>(num, den);
    if swap {
        if cos >= 0.0 { FRAC_PI_2 - t } else { FRAC_PI_2 + t }
    } else if cos > 0.0 {
        t
    } else {
        PI - t
    }
}

const EXP_P: [f64; 3] = [1.261_771_930_748_106e-4, 3.029_944_077_074_419_6e-2, 1.0];
const EXP_Q: [f64; 4] =
    [3.001_985_051_386_644_5e-6, 2.524_483_403_496_841e-3, 2.272_655_482_081_550_3e-1, 2.0];
/// ln 2 split so that k·LN2_HI is exact for |k| < 2¹¹.
const LN2_HI: f64 = 6.931_457_519_531_25e-1;
const LN2_LO: f64 = 1.428_606_820_309_417_2e-6;

/// e^x, within 2 ulp of `f64::exp`; 0 below −708 (no subnormals), +∞ above 709.
/// No branch (the range is clamped and the ends selected), so node loops vectorize.
#[inline(always)]
pub fn exp(x: f64) -> f64 {
    exp_with::<false>(x)
}

/// [`exp`] for the node loops (fused).
#[inline(always)]
pub fn exp_fused(x: f64) -> f64 {
    exp_with::<true>(x)
}

#[inline(always)]
fn exp_with<const FUSED: bool>(x: f64) -> f64 {
    let m = madd::<FUSED>;
    // round to nearest by the 1.5·2⁵² trick (`f64::round` is a libm call on baseline
    // x86-64); the integer k then sits in the low bits of `shifted`
    const SHIFTER: f64 = 6_755_399_441_055_744.0;
    let clamped = x.clamp(-708.0, 709.0); // NaN stays NaN
    let shifted = m(std::f64::consts::LOG2_E, clamped, SHIFTER);
    let k = shifted - SHIFTER;
    // k·LN2_HI is exact: fused or not, the first step rounds alike
    let r = m(-k, LN2_LO, m(-k, LN2_HI, clamped));
    let rr = r * r;
    let p = r * m(m(EXP_P[0], rr, EXP_P[1]), rr, EXP_P[2]);
    let q = m(m(m(EXP_Q[0], rr, EXP_Q[1]), rr, EXP_Q[2]), rr, EXP_Q[3]);
    let e = 1.0 + 2.0 * (p / (q - p));
    // 2^k for k in [−1022, 1023]: k + 1023 into the exponent field, by integer arithmetic
    let k_bits = shifted.to_bits().wrapping_sub(SHIFTER.to_bits());
    let scaled = e * f64::from_bits(k_bits.wrapping_add(1023) << 52);
    if x < -708.0 {
        0.0
    } else if x > 709.0 {
        f64::INFINITY
    } else {
        scaled
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ulps(a: f64, b: f64) -> f64 {
        (a - b).abs() / (b.abs().max(f64::MIN_POSITIVE) * f64::EPSILON)
    }

    #[test]
    fn agrees_with_the_library_atan2() {
        let mut rnd = crate::testing::uniform(0x2545_f491_4f6c_dd1d);
        let mut worst = 0.0f64;
        for _ in 0..200_000 {
            let theta = if rnd() < 0.5 { std::f64::consts::PI * rnd() } else { 1e-9 * rnd() };
            let scale = 10f64.powf(8.0 * rnd() - 4.0);
            let (s, c) = theta.sin_cos();
            let (s, c) = (s * scale, c * scale);
            worst = worst.max(ulps(angle_of(s, c), s.atan2(c)));
            if s > 0.0 {
                worst = worst.max(ulps(angle_of_norm(s, c), s.atan2(c)));
            }
        }
        assert!(worst <= 2.0, "{worst} ulp");
        for (s, c) in [(0.0, 1.0), (0.0, -1.0), (1.0, 0.0), (1.0, 1.0), (1.0, -1.0), (0.0, 0.0)] {
            assert!(ulps(angle_of(s, c), f64::atan2(s, c)) <= 1.0, "({s}, {c})");
        }
        assert!(angle_of(f64::NAN, 1.0).is_nan());
    }

    #[test]
    fn exp_agrees_with_the_library() {
        let mut rnd = crate::testing::uniform(0x853c_49e6_748f_ea9b);
        let mut worst = 0.0f64;
        for _ in 0..200_000 {
            let t = rnd();
            let x = if t < 0.5 { 1400.0 * t - 700.0 } else { 4.0 * t - 3.0 };
            worst = worst.max(ulps(exp(x), x.exp()));
            worst = worst.max(ulps(exp_fused(x), x.exp()));
        }
        assert!(worst <= 2.0, "{worst} ulp");
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(exp(-800.0), 0.0);
        assert_eq!(exp(f64::NEG_INFINITY), 0.0);
        assert!(exp(f64::NAN).is_nan());
        assert_eq!(exp(800.0), f64::INFINITY);
        assert!(ulps(exp(709.0), 709f64.exp()) <= 2.0);
        assert!(ulps(exp(-708.0), (-708f64).exp()) <= 2.0);
    }
}
