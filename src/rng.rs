//! The crate's one random number generator and the one way seeds are made.
//!
//! Every random draw in mfea-rl comes from a [`Rng`] built by [`rng_for`] from a seed that
//! [`derive_seed`] computes from the run seed, a [`Purpose`] and stable integer keys (generation,
//! genome id, task, episode). Nothing draws from thread-local or scheduling-dependent state, so a
//! result depends only on its seed and key, never on the thread count or the order of work.
//!
//! Not here: the distributions of particular environments (see `env`).

use rand::SeedableRng;

/// ChaCha with 8 rounds: fast, and portable (the same stream on every platform and word size).
pub type Rng = rand::rngs::ChaCha8Rng;

/// What a derived seed is for; part of the key so that streams for different uses never collide.
///
/// The discriminants are written into seeds: never renumber a variant, only add new ones.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u64)]
pub enum Purpose {
    /// One run of one experiment, from the pipeline's root seed.
    Run = 1,
    /// The reset of one fitness-evaluation episode.
    TrainingEpisode = 2,
    /// The reset of one test episode (replay), disjoint from every training episode.
    TestEpisode = 3,
    /// The operators' random stream for one generation.
    Generation = 4,
    /// A free-standing simulation (demos, benchmarks).
    Simulation = 5,
    /// MFEA-II's noise samples and rmp perturbations after one generation.
    RmpLearning = 6,
    /// The reset of one training episode of a gradient learner (key: task, episode).
    LearnerEpisode = 7,
    /// A gradient learner's own stream: initialisation, exploration, replay sampling (key: task).
    LearnerStream = 8,
    /// The reset of one episode of a gradient learner's greedy evaluation (key: task,
    /// evaluation, episode).
    LearnerEvaluation = 9,
    /// mfea-dql: which evaluation episodes of a generation go into a task's replay memory
    /// (key: generation, task).
    HybridMemory = 10,
    /// mfea-dql: the replay batches of one refinement (key: generation, genome id).
    Refinement = 11,
    /// The inputs of a comparison of the four-lane math with libm (key: first input's index).
    MathCheck = 12,
}

/// SplitMix64's output function: a bijection on u64 with full avalanche.
fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

const GOLDEN_GAMMA: u64 = 0x9e37_79b9_7f4a_7c15;

/// Derives a seed from a parent seed, a purpose and keys, by a fixed, documented function:
///
/// ```text
/// h = mix64(parent ^ GAMMA);  h = mix64(h ^ (purpose + GAMMA))
/// for each key k:  h = mix64(h ^ (k + GAMMA))       (additions wrap; GAMMA = 0x9e3779b97f4a7c15)
/// ```
///
/// Each step feeds a bijection, so different key sequences of the same length give different
/// seeds except by a 64-bit collision. Anyone can recompute a seed from this formula alone.
pub fn derive_seed(parent: u64, purpose: Purpose, keys: &[u64]) -> u64 {
    let absorb = |h: u64, word: u64| mix64(h ^ word.wrapping_add(GOLDEN_GAMMA));
    let h = absorb(mix64(parent ^ GOLDEN_GAMMA), purpose as u64);
    keys.iter().fold(h, |h, &k| absorb(h, k))
}

/// The generator for a seed: its 32-byte ChaCha key is the SplitMix64 stream started at `seed`
/// (four little-endian words), so the mapping does not depend on rand's own seeding helpers.
pub fn rng_for(seed: u64) -> Rng {
    let mut key = [0u8; 32];
    let mut state = seed;
    for chunk in key.chunks_exact_mut(8) {
        state = state.wrapping_add(GOLDEN_GAMMA);
        chunk.copy_from_slice(&mix64(state).to_le_bytes());
    }
    Rng::from_seed(key)
}

/// A uniform draw in `[0, 1)`: the top 53 bits of one `u64`, the usual exact construction.
pub fn unit_f64(rng: &mut Rng) -> f64 {
    use rand::Rng as _;
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// A uniform integer in `0..n` from one draw: the high 64 bits of `draw * n` (Lemire's method
/// without the rejection step; the bias is below 2^-50 for our sizes).
pub fn below(n: usize, rng: &mut Rng) -> usize {
    use rand::Rng as _;
    ((rng.next_u64() as u128 * n as u128) >> 64) as usize
}

/// A standard normal draw by Marsaglia's polar method (only `+ - * /`, `sqrt` and our `ln`, so
/// the same bits everywhere).
pub(crate) fn standard_normal(rng: &mut Rng) -> f64 {
    loop {
        let (u, v) = (2.0 * unit_f64(rng) - 1.0, 2.0 * unit_f64(rng) - 1.0);
        let s = u * u + v * v;
        if s > 0.0 && s < 1.0 {
            return u * (-2.0 * crate::detmath::ln(s) / s).sqrt();
        }
    }
}

/// A uniform draw in `[low, high)`, computed as numpy's `Generator.uniform` does:
/// `low + (high - low) * unit`.
pub fn uniform(rng: &mut Rng, low: f64, high: f64) -> f64 {
    low + (high - low) * unit_f64(rng)
}

/// A source of uniform draws in `[low, high)`: what an environment's reset reads. Ours ([`Rng`])
/// for runs; numpy's PCG64 (`vector`) where a reset must be Gymnasium's for the same seed.
pub trait Uniform {
    fn uniform(&mut self, low: f64, high: f64) -> f64;
}

impl Uniform for Rng {
    fn uniform(&mut self, low: f64, high: f64) -> f64 {
        uniform(self, low, high)
    }
}

/// FNV-1a, 64 bits: a stable hash of a name for seed keys.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derived_seeds_depend_on_every_part_of_the_key() {
        let base = derive_seed(7, Purpose::TrainingEpisode, &[1, 2, 3]);
        assert_eq!(base, derive_seed(7, Purpose::TrainingEpisode, &[1, 2, 3]));
        assert_ne!(base, derive_seed(8, Purpose::TrainingEpisode, &[1, 2, 3]));
        assert_ne!(base, derive_seed(7, Purpose::TestEpisode, &[1, 2, 3]));
        assert_ne!(base, derive_seed(7, Purpose::TrainingEpisode, &[1, 3, 2]));
        assert_ne!(base, derive_seed(7, Purpose::TrainingEpisode, &[1, 2]));
    }

    #[test]
    fn the_seed_formula_is_pinned() {
        // Values computed independently (Python, from the formula in the doc comment). Changing
        // them breaks the replay of every recorded log: they are part of the format.
        assert_eq!(derive_seed(0, Purpose::Run, &[]), 0x4870_e329_6270_82a1);
        assert_eq!(derive_seed(1, Purpose::TrainingEpisode, &[3, 4, 5, 6]), 0xf193_6465_3ad6_f0e4);
        assert_eq!(derive_seed(u64::MAX, Purpose::TestEpisode, &[u64::MAX]), 0x3906_695c_5160_299e);
    }

    #[test]
    fn uniform_draws_stay_in_their_half_open_interval() {
        let mut rng = rng_for(42);
        for _ in 0..10_000 {
            let x = uniform(&mut rng, -0.05, 0.05);
            assert!((-0.05..0.05).contains(&x), "{x}");
        }
    }

    #[test]
    fn the_same_seed_gives_the_same_stream() {
        let a: Vec<f64> = (0..8)
            .map({
                let mut r = rng_for(9);
                move |_| unit_f64(&mut r)
            })
            .collect();
        let b: Vec<f64> = (0..8)
            .map({
                let mut r = rng_for(9);
                move |_| unit_f64(&mut r)
            })
            .collect();
        assert_eq!(a, b);
    }
}
