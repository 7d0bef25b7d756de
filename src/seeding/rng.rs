//! The random stream of the seeding: xoshiro256** seeded through SplitMix64, written out here so
//! that a seed in a scene file means the same configuration on every platform and in every
//! version of the crate.

/// xoshiro256** (Blackman & Vigna 2018, ACM TOMS 47, 36), seeded through SplitMix64 (Steele,
/// Lea & Flood 2014), as their authors recommend.
///
/// Written by hand on purpose: it is twenty lines, so a dependency is not worth it, and a
/// generator that is part of this crate cannot change its stream between crate versions or
/// platforms — a seed in a scene file keeps meaning the same configuration forever. Not
/// cryptographic.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Rng {
    s: [u64; 4],
}

/// One step of SplitMix64: advances `state` and returns the next output.
pub fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

impl Rng {
    /// A generator whose 256-bit state is four SplitMix64 outputs from `seed`.
    pub fn seed_from_u64(seed: u64) -> Self {
        let mut sm = seed;
        Self { s: [splitmix64(&mut sm), splitmix64(&mut sm), splitmix64(&mut sm), splitmix64(&mut sm)] }
    }

    /// A generator with the given raw state (not all zero; an all-zero state is replaced by
    /// the SplitMix64 seeding of 0).
    pub fn from_state(s: [u64; 4]) -> Self {
        if s == [0; 4] {
            Self::seed_from_u64(0)
        } else {
            Self { s }
        }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// The raw state (to save in a checkpoint; [`Self::from_state`] restores it).
    pub fn state(&self) -> [u64; 4] {
        self.s
    }

    /// A standard normal deviate by the Box–Muller transform of two uniforms (the cosine
    /// branch; the sine branch is not kept, so the state alone defines the stream).
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform(); // (0, 1]
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }

    /// A uniform double in `[0, 1)` (the top 53 bits).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}
