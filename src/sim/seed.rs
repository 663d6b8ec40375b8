//! Seeds: every run's generator is seeded from `(study seed, speed index,
//! run index)` by SplitMix64 mixing, so a run can be replayed alone and a
//! study's result does not depend on thread count or order.

/// SplitMix64 finaliser (Steele, Lea, Flood 2014).
#[inline]
pub fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The seed of run `run` at speed index `speed` of a study seeded `study`.
pub fn run_seed(study: u64, speed: usize, run: usize) -> u64 {
    splitmix64(splitmix64(splitmix64(study) ^ speed as u64) ^ run as u64)
}
