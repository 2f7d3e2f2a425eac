//! Seeds: every random draw in cutbench comes from a [`StdRng`] seeded from the run's seed and
//! a tag naming what it is for, so adding a new random stream never shifts an existing one and
//! results do not depend on the order (or thread) in which work is done.

use rand::rngs::StdRng;
use rand::SeedableRng;

/// SplitMix64 finaliser: a fixed, portable 64-bit mix.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A seed derived from `seed` and `tag` (FNV-1a of the tag, mixed with the seed).
///
/// ```
/// use cutbench::seed::derive_seed;
/// assert_eq!(derive_seed(7, "split"), derive_seed(7, "split"));
/// assert_ne!(derive_seed(7, "split"), derive_seed(7, "init"));
/// assert_ne!(derive_seed(7, "split"), derive_seed(8, "split"));
/// ```
pub fn derive_seed(seed: u64, tag: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in tag.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    mix(seed ^ mix(h))
}

/// A generator for the stream `tag` of run `seed`.
pub fn rng(seed: u64, tag: &str) -> StdRng {
    StdRng::seed_from_u64(derive_seed(seed, tag))
}
