//! A seeded xorshift generator for unit tests that want many reproducible random inputs
//! (no crate needed for that): `unit(seed)` yields f32s in [0, 1), 24 bits each.

/// Values in [0, 1) from a xorshift64 stream started at `seed` (which must not be 0).
pub fn unit(mut seed: u64) -> impl FnMut() -> f32 {
    move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 40) as f32 / (1u64 << 24) as f32
    }
}
