//! The target simulation node's protocol: publish the targets' positions ahead of the world.

use crate::TARGET_LOOKAHEAD;
use argus_core::{MissionConfig, TargetSim};
use argus_msgs::TargetStatesMsg;

/// The state of `target_sim_node`: the mission's targets, simulated from its seed.
pub struct TargetSimRuntime {
    mission_id: u64,
    steps: u32,
    sim: TargetSim,
}

impl TargetSimRuntime {
    /// The targets of a mission.
    pub fn new(config: &MissionConfig, mission_id: u64) -> Self {
        Self {
            mission_id,
            steps: config.steps,
            sim: TargetSim::new(config),
        }
    }

    /// The states to publish once the world is at `world_step`: every step not yet
    /// published up to `world_step + TARGET_LOOKAHEAD / 2` (and at most the mission's last).
    pub fn states_ahead_of(&mut self, world_step: u32) -> Vec<TargetStatesMsg> {
        let upto = (world_step + TARGET_LOOKAHEAD / 2).min(self.steps);
        let mut out = Vec::new();
        while self.sim.current_step() < upto {
            self.sim.step();
            let t = self.sim.targets();
            out.push(TargetStatesMsg {
                mission_id: self.mission_id,
                step: self.sim.current_step(),
                x: t.x.clone(),
                y: t.y.clone(),
            });
        }
        out
    }

    /// Whether every step's states have been produced.
    pub fn is_done(&self) -> bool {
        self.sim.current_step() >= self.steps
    }
}
