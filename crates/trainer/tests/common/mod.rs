//! What the trainer's integration tests share.

use argus_core::MissionConfig;
use argus_trainer::PpoConfig;

/// A mission and PPO settings small enough for a debug build: 2 UAVs, 16 steps, 3 episodes.
pub fn small() -> (MissionConfig, PpoConfig) {
    let mission = MissionConfig {
        grid_length: 15,
        grid_width: 15,
        uavs: 2,
        targets: 3,
        steps: 16,
        seed: 40,
        ..MissionConfig::default()
    };
    let ppo = PpoConfig {
        episodes: 3,
        minibatch: 16,
        epochs_policy: 2,
        epochs_value: 2,
        seed: 9,
        ..PpoConfig::default()
    };
    (mission, ppo)
}
