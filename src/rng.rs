//! Seeded random streams. Every random thing in meta takes a seed; work split into
//! replicates draws from the stream (seed, index), so that results do not depend on
//! how many threads run them or in which order.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The random stream `index` of `seed`.
pub fn stream(seed: u64, index: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(index);
    rng
}

/// Named streams of one run, so that adding draws to one part does not shift another.
pub mod streams {
    pub const POSES: u64 = 0;
    pub const NOISE: u64 = 1;
    pub const SPLIT: u64 = 2;
    pub const FOLDS: u64 = 3;
    pub const TRACKER: u64 = 4;
    /// A simulated machine's repeatability at its test poses.
    pub const TEST_POSES: u64 = 5;
    /// Draw d of a toleranced standard's figure uses stream `FIGURE_DRAWS + d`.
    pub const FIGURE_DRAWS: u64 = 3 << 32;
    /// Replicate r of a resampling scheme uses stream `REPLICATES + r`.
    pub const REPLICATES: u64 = 1 << 32;
    /// Draw r of a Monte Carlo propagation (JCGM 101) uses stream `MONTE_CARLO + r`.
    pub const MONTE_CARLO: u64 = 2 << 32;
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let a: Vec<u64> = (0..4).map(|_| 0).scan(stream(5, 3), |r, _| Some(r.random())).collect();
        let b: Vec<u64> = (0..4).map(|_| 0).scan(stream(5, 3), |r, _| Some(r.random())).collect();
        let c: Vec<u64> = (0..4).map(|_| 0).scan(stream(5, 4), |r, _| Some(r.random())).collect();
        assert_eq!(a, b);
        assert_ne!(a, c);
    }
}
