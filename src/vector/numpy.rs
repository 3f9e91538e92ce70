//! numpy's default generator, as Gymnasium seeds it: `Generator(PCG64(SeedSequence(seed)))`,
//! and its `uniform` (`low + (high - low) * random()`), so that an environment reset from a
//! seed starts where Gymnasium's does, bit for bit.
//!
//! Not here: any other numpy distribution (the resets read only `uniform`), or our own RNG
//! (`rng`), which the runs use.

use crate::rng::Uniform;

/// numpy's `SeedSequence` constants (`numpy/random/bit_generator.pyx`).
const INIT_A: u32 = 0x43b0_d7e5;
const MULT_A: u32 = 0x931e_8875;
const INIT_B: u32 = 0x8b51_f9dd;
const MULT_B: u32 = 0x58f3_8ded;
const MIX_MULT_L: u32 = 0xca01_f9dd;
const MIX_MULT_R: u32 = 0x4973_f715;
const XSHIFT: u32 = 16;
const POOL_SIZE: usize = 4;

/// PCG64's 128-bit LCG multiplier.
const MULTIPLIER: u128 = (2_549_297_995_355_413_924 << 64) + 4_865_540_595_714_422_341;

/// `Generator(PCG64(SeedSequence(entropy)))`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NumpyRng {
    state: u128,
    increment: u128,
}

impl NumpyRng {
    /// As `np.random.default_rng(seed)` and Gymnasium's `seeding.np_random(seed)` for a
    /// non-negative integer seed.
    pub(crate) fn from_seed(seed: u128) -> Self {
        let mut words = Vec::new();
        let mut rest = seed;
        while rest > 0 || words.is_empty() {
            words.push(rest as u32);
            rest >>= 32;
        }
        let pool = seed_sequence_pool(&words);
        let state = generate_state(&pool, 8);
        // `generate_state(4, np.uint64)`: pairs of words, the low one first.
        let word = |i: usize| u64::from(state[2 * i]) | (u64::from(state[2 * i + 1]) << 32);
        let initial = (u128::from(word(0)) << 64) | u128::from(word(1));
        let sequence = (u128::from(word(2)) << 64) | u128::from(word(3));
        let mut rng = Self { state: 0, increment: (sequence << 1) | 1 };
        rng.step();
        rng.state = rng.state.wrapping_add(initial);
        rng.step();
        rng
    }

    fn step(&mut self) {
        self.state = self.state.wrapping_mul(MULTIPLIER).wrapping_add(self.increment);
    }

    /// PCG64's XSL-RR output of the next state.
    pub(crate) fn next_u64(&mut self) -> u64 {
        self.step();
        let folded = ((self.state >> 64) as u64) ^ (self.state as u64);
        folded.rotate_right((self.state >> 122) as u32)
    }

    /// `Generator.random()`: 53 bits in `[0, 1)`.
    pub fn random(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / 9_007_199_254_740_992.0)
    }
}

impl Uniform for NumpyRng {
    fn uniform(&mut self, low: f64, high: f64) -> f64 {
        low + (high - low) * self.random()
    }
}

fn hashmix(value: u32, hash: &mut u32) -> u32 {
    let mut value = value ^ *hash;
    *hash = hash.wrapping_mul(MULT_A);
    value = value.wrapping_mul(*hash);
    value ^ (value >> XSHIFT)
}

fn mix(x: u32, y: u32) -> u32 {
    let result = MIX_MULT_L.wrapping_mul(x).wrapping_sub(MIX_MULT_R.wrapping_mul(y));
    result ^ (result >> XSHIFT)
}

/// `SeedSequence(entropy).pool` for entropy given as 32-bit words, the lowest first.
fn seed_sequence_pool(entropy: &[u32]) -> [u32; POOL_SIZE] {
    let mut hash = INIT_A;
    let mut pool = [0u32; POOL_SIZE];
    for (i, slot) in pool.iter_mut().enumerate() {
        *slot = hashmix(entropy.get(i).copied().unwrap_or(0), &mut hash);
    }
    for source in 0..POOL_SIZE {
        for target in 0..POOL_SIZE {
            if source != target {
                pool[target] = mix(pool[target], hashmix(pool[source], &mut hash));
            }
        }
    }
    for &extra in entropy.iter().skip(POOL_SIZE) {
        for slot in &mut pool {
            *slot = mix(*slot, hashmix(extra, &mut hash));
        }
    }
    pool
}

/// `SeedSequence.generate_state(words, np.uint32)`.
fn generate_state(pool: &[u32; POOL_SIZE], words: usize) -> Vec<u32> {
    let mut hash = INIT_B;
    (0..words)
        .map(|i| {
            let mut value = pool[i % POOL_SIZE] ^ hash;
            hash = hash.wrapping_mul(MULT_B);
            value = value.wrapping_mul(hash);
            value ^ (value >> XSHIFT)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// From numpy 2.4: `g = np.random.default_rng(seed); [g.bit_generator.random_raw() for _ in
    /// range(3)]` and `g.random()` after them, for seeds 0, 42 and 2**70 + 5.
    #[test]
    fn the_generator_draws_what_numpy_draws_for_the_same_seed() {
        for (seed, raw, random) in PINNED {
            let mut rng = NumpyRng::from_seed(seed);
            let drawn: Vec<u64> = (0..3).map(|_| rng.next_u64()).collect();
            assert_eq!(drawn, raw, "seed {seed}");
            assert_eq!(rng.random().to_bits(), random.to_bits(), "seed {seed}");
        }
    }

    const PINNED: [(u128, [u64; 3], f64); 3] = [
        (0, [11749869230777074271, 4976686463289251617, 755828109848996024], 0.016527635528529094),
        (42, [14276969152011380360, 8095878257575067585, 15838336090824644132], 0.6973680290593639),
        (
            (1 << 70) + 5,
            [3587524521391444381, 4998030414649775796, 10947254250127787920],
            0.15419280551183578,
        ),
    ];
}
