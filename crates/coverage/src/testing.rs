//! Helpers shared by the unit tests.

/// A deterministic stream of uniform numbers in [0, 1) (xorshift64, 53-bit mantissa):
/// seeded sweeps without a dev-dependency in the module tests.
pub(crate) fn uniform(seed: u64) -> impl FnMut() -> f64 {
    let mut state = seed.max(1);
    move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    }
}
