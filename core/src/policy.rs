//! The seam between an agent and whatever chooses its moves.

use crate::agent::Sensing;
use crate::config::MissionConfig;
use crate::geometry::{Action, Cell, Footprint, Grid};
use crate::maps::{Knowledge, ObsParams};
use crate::rng::Rng;

/// Everything a policy may use: one UAV's own sensing and merged maps, and the mission's
/// public parameters. Never the world's truth.
pub struct AgentView<'a> {
    /// The UAV's id.
    pub id: u16,
    /// The mission configuration.
    pub config: &'a MissionConfig,
    /// The sensing footprint.
    pub footprint: &'a Footprint,
    /// What the UAV sensed this step.
    pub sensing: &'a Sensing,
    /// Its merged maps.
    pub knowledge: &'a Knowledge,
}

impl AgentView<'_> {
    /// The UAV's cell.
    pub fn cell(&self) -> Cell {
        self.sensing.cell
    }

    /// The current step.
    pub fn step(&self) -> u32 {
        self.sensing.step
    }

    /// The grid.
    pub fn grid(&self) -> Grid {
        Grid::of(self.config)
    }

    /// Whether `a` keeps the UAV on the grid.
    pub fn is_valid(&self, a: Action) -> bool {
        self.grid().contains(a.apply(self.cell()))
    }

    /// The actions that keep the UAV on the grid, in index order.
    pub fn valid_actions(&self) -> impl Iterator<Item = Action> + '_ {
        Action::all().filter(|&a| self.is_valid(a))
    }

    /// Writes o_t (spec §4) into `out` (`4 * crop * crop` floats).
    pub fn write_observation(&self, out: &mut [f32]) {
        let p = ObsParams::of(self.config);
        self.knowledge
            .write_observation(self.id, self.cell(), self.step(), p, out);
    }
}

/// Chooses one UAV's next move from its local knowledge. One instance per UAV, so a policy
/// may keep memory; all randomness must come from `rng`, the UAV's own stream.
pub trait Policy: Send {
    /// The action for the current step.
    fn act(&mut self, view: &AgentView<'_>, rng: &mut Rng) -> Action;
}

/// Builds one policy instance per UAV of a mission.
pub trait PolicyFactory: Sync {
    /// A fresh policy for UAV `id` of a mission with this configuration.
    fn build(&self, config: &MissionConfig, id: u16) -> Box<dyn Policy>;
}

impl<F> PolicyFactory for F
where
    F: Fn(&MissionConfig, u16) -> Box<dyn Policy> + Sync,
{
    fn build(&self, config: &MissionConfig, id: u16) -> Box<dyn Policy> {
        self(config, id)
    }
}
