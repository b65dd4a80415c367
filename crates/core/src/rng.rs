//! Seeded random streams. The world draws from stream 0 of the mission seed, UAV `i` from
//! stream `i + 1`, so a UAV's choices do not depend on when, where or in which order it is
//! stepped: the in-process simulator and one process per UAV draw the same numbers.

use rand::SeedableRng;
pub use rand_chacha::ChaCha8Rng as Rng;

/// The world's stream (placement, target motion) for a mission seed.
pub fn world_stream(seed: u64) -> Rng {
    let mut rng = Rng::seed_from_u64(seed);
    rng.set_stream(0);
    rng
}

/// UAV `id`'s own stream (its policy's choices) for a mission seed.
pub fn uav_stream(seed: u64, id: u16) -> Rng {
    let mut rng = Rng::seed_from_u64(seed);
    rng.set_stream(u64::from(id) + 1);
    rng
}

/// The lossy radio's stream, apart from the world's (0) and every UAV's (1..=M).
const LINK_STREAM: u64 = u64::MAX;

/// The `index`-th uniform draw in [0, 1) of the lossy radio's stream for a mission seed: a
/// counter-based draw (ChaCha at word position `2 * index`), so that it depends on nothing but
/// the seed and the index.
pub fn link_draw(seed: u64, index: u128) -> f64 {
    use rand::Rng as _;
    let mut rng = Rng::seed_from_u64(seed);
    rng.set_stream(LINK_STREAM);
    rng.set_word_pos(2 * index);
    rng.random::<f64>()
}

/// Seed of episode `index` of an evaluation or training run started from `base`.
pub fn episode_seed(base: u64, index: u64) -> u64 {
    base.wrapping_add(index)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngCore;

    #[test]
    fn streams_are_distinct_and_reproducible() {
        let a = world_stream(7).next_u64();
        assert_eq!(a, world_stream(7).next_u64());
        assert_ne!(a, uav_stream(7, 0).next_u64());
        assert_ne!(uav_stream(7, 0).next_u64(), uav_stream(7, 1).next_u64());
        assert_ne!(a, world_stream(8).next_u64());
    }
}
