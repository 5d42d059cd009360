//! SplitMix64 (Steele, Lea and Flood, "Fast splittable pseudorandom number generators", OOPSLA
//! 2014; the finaliser is Stafford's "Mix13" variant of MurmurHash3's `fmix64`, as in Java's
//! `SplittableRandom` and Vigna's reference `splitmix64.c`): the workspace's one small seeded
//! generator, for episode seeds, test fixtures and generated test vectors. Not cryptographic; its
//! whole point is that a seed gives the same numbers on every machine and in every crate.
//!
//! ```
//! use policy_core::splitmix::{GOLDEN_GAMMA, SplitMix64, mix64};
//!
//! let mut rng = SplitMix64::new(0);
//! assert_eq!(rng.next_u64(), 0xE220_A839_7B1D_CDAF);
//! // The stream is the finaliser of the Weyl sequence `seed + k * GOLDEN_GAMMA`, k = 1, 2, ...
//! assert_eq!(rng.next_u64(), mix64(2u64.wrapping_mul(GOLDEN_GAMMA)));
//! ```

/// The Weyl sequence increment, `2^64 / phi` rounded to odd: each state is the last plus this.
pub const GOLDEN_GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// The SplitMix64 finaliser: a bijection of `u64` whose every output bit depends on every input
/// bit (`z ^= z >> 30; z *= 0xBF58476D1CE4E5B9; z ^= z >> 27; z *= 0x94D049BB133111EB;
/// z ^ z >> 31`, wrapping). Also usable on its own to hash a seed and an index into a new seed.
pub const fn mix64(z: u64) -> u64 {
    let z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    let z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A SplitMix64 stream: state `seed + k * GOLDEN_GAMMA` after `k` draws, each draw the
/// [`mix64`] of the new state.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// The stream of `seed` (every seed is a valid one, 0 included).
    pub const fn new(seed: u64) -> Self {
        Self { state: seed }
    }

    /// The next 64 random bits.
    pub const fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(GOLDEN_GAMMA);
        mix64(self.state)
    }

    /// Uniform in `[0, 1)`: the top 24 bits of [`Self::next_u64`] over `2^24`, so every value is
    /// exact in f32.
    pub fn next_f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u32 << 24) as f32
    }

    /// Uniform in `[lo, hi)`: `lo + (hi - lo) * u` with `u` from [`Self::next_f32`] (f32
    /// rounding can give `hi` itself when the span is much wider than `lo`'s spacing).
    pub fn uniform(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.next_f32()
    }

    /// An index in `0..n`: [`Self::next_u64`] modulo `n` (biased by at most `n / 2^64`, nothing
    /// for the sizes of fixtures). `n == 0` gives 0 (one draw is still taken).
    pub fn below(&mut self, n: usize) -> usize {
        self.next_u64().checked_rem(n as u64).unwrap_or(0) as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_zero_gives_the_reference_outputs() {
        // Vigna's splitmix64.c with x = 0.
        let mut rng = SplitMix64::new(0);
        assert_eq!(rng.next_u64(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(rng.next_u64(), 0x6E78_9E6A_A1B9_65F4);
        assert_eq!(rng.next_u64(), 0x06C4_5D18_8009_454F);
    }

    #[test]
    fn mix64_is_the_finaliser_of_the_stream() {
        assert_eq!(mix64(0), 0);
        assert_eq!(mix64(GOLDEN_GAMMA), 0xE220_A839_7B1D_CDAF);
        let mut rng = SplitMix64::new(12345);
        for k in 1..=100u64 {
            assert_eq!(
                rng.next_u64(),
                mix64(12345u64.wrapping_add(k.wrapping_mul(GOLDEN_GAMMA)))
            );
        }
        // The state wraps.
        let mut rng = SplitMix64::new(u64::MAX);
        assert_eq!(
            rng.next_u64(),
            mix64(GOLDEN_GAMMA.wrapping_sub(1)),
            "wrapping add"
        );
    }

    #[test]
    fn helpers_map_the_same_draws() {
        let mut a = SplitMix64::new(7);
        let mut b = a.clone();
        let bits = b.next_u64();
        assert_eq!(a.next_f32(), (bits >> 40) as f32 / 16_777_216.0);
        let bits = b.next_u64();
        let u = (bits >> 40) as f32 / 16_777_216.0;
        assert_eq!(a.uniform(-2.0, 6.0), -2.0 + 8.0 * u);
        let bits = b.next_u64();
        assert_eq!(a.below(25), (bits % 25) as usize);
        b.next_u64();
        assert_eq!(a.below(0), 0);
        assert_eq!(a, b, "each helper takes exactly one draw");
        let mut c = SplitMix64::new(99);
        assert!((0..10_000).all(|_| (0.0..1.0).contains(&c.next_f32())));
    }
}
