//! A deterministic random sequence for the unit tests: a 64-bit linear congruential
//! generator (Knuth's MMIX constants), the same values on every machine.

/// Advances `seed` and returns its new state.
pub(crate) fn next_state(seed: &mut u64) -> u64 {
    *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    *seed
}

/// A uniform value in [0, 1) from the sequence of `seed` (its top 53 bits).
pub(crate) fn uniform(seed: &mut u64) -> f64 {
    (next_state(seed) >> 11) as f64 / (1u64 << 53) as f64
}
