//! The target simulation node's protocol: publish the targets' positions ahead of the world.

use crate::TARGET_LOOKAHEAD;
use argus_auth::{Key, Role};
use argus_core::{MissionConfig, TargetSim};
use argus_msgs::{MissionMetricsMsg, TargetStatesMsg, WireError};

/// The state of `target_sim_node`: the mission's targets, simulated from its seed.
pub struct TargetSimRuntime {
    mission_id: u64,
    steps: u32,
    sim: TargetSim,
    key: Option<Key>,
}

impl TargetSimRuntime {
    /// The targets of a mission.
    pub fn new(config: &MissionConfig, mission_id: u64) -> Self {
        Self {
            mission_id,
            steps: config.steps,
            sim: TargetSim::new(config),
            key: None,
        }
    }

    /// Tags the states and checks the world's clock under this node's mission key
    /// (docs/security.md).
    pub fn with_key(mut self, key: Key) -> Self {
        self.key = Some(key);
        self
    }

    /// The world's step from a metrics message (the clock this node follows), if it is this
    /// mission's and, when authenticated, its tag verifies.
    pub fn clock(&self, mut msg: MissionMetricsMsg) -> Result<u32, WireError> {
        if msg.mission_id != self.mission_id {
            return Err(WireError::Mission {
                got: msg.mission_id,
                expected: self.mission_id,
            });
        }
        if let Some(k) = &self.key {
            argus_msgs::check(&mut msg, k, &Role::TargetSim.to_string())?;
        }
        Ok(msg.step)
    }

    /// The states to publish once the world is at `world_step`: every step not yet
    /// published up to `world_step + TARGET_LOOKAHEAD / 2` (and at most the mission's last).
    pub fn states_ahead_of(&mut self, world_step: u32) -> Vec<TargetStatesMsg> {
        let upto = (world_step + TARGET_LOOKAHEAD / 2).min(self.steps);
        let mut out = Vec::new();
        while self.sim.current_step() < upto {
            self.sim.step();
            let t = self.sim.targets();
            let mut msg = TargetStatesMsg {
                mission_id: self.mission_id,
                step: self.sim.current_step(),
                x: t.x.clone(),
                y: t.y.clone(),
                auth: Default::default(),
            };
            if let Some(k) = &self.key {
                argus_msgs::seal(&mut msg, k);
            }
            out.push(msg);
        }
        out
    }

    /// Whether every step's states have been produced.
    pub fn is_done(&self) -> bool {
        self.sim.current_step() >= self.steps
    }
}
