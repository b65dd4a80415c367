//! The seam between an agent and whatever chooses its moves.

use crate::config::MissionConfig;
use crate::geometry::{Action, Cell, Footprint, Grid};
use crate::maps::{Knowledge, ObsParams};
use crate::rng::Rng;
use crate::sensing::Sensing;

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

    /// Writes o_t (docs/model.md §4) into `out` (`4 * crop * crop` floats).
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

/// How a learned policy turns action probabilities into an action (docs/model.md §5, switch
/// `exec`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActionSelection {
    /// Draw from the probabilities with the UAV's own stream.
    #[default]
    Sample,
    /// The most probable action (lowest index on ties).
    Greedy,
}

impl ActionSelection {
    /// The action for `probs` (9 probabilities, in [`Action`] index order). Sampling uses one
    /// uniform draw; a distribution that does not sum to 1 through float error picks the last
    /// action with non-zero mass.
    pub fn choose(self, probs: &[f32], rng: &mut Rng) -> Action {
        use rand::Rng as _;
        assert_eq!(probs.len(), Action::COUNT, "one probability per action");
        let index = match self {
            ActionSelection::Greedy => {
                probs
                    .iter()
                    .enumerate()
                    .fold((0, f32::NEG_INFINITY), |best, (i, &p)| {
                        if p > best.1 {
                            (i, p)
                        } else {
                            best
                        }
                    })
                    .0
            }
            ActionSelection::Sample => {
                let u: f32 = rng.random();
                let mut acc = 0.0;
                let mut last = 0;
                let mut pick = None;
                for (i, &p) in probs.iter().enumerate() {
                    if p > 0.0 {
                        last = i;
                    }
                    acc += p;
                    if pick.is_none() && u < acc {
                        pick = Some(i);
                    }
                }
                pick.unwrap_or(last)
            }
        };
        Action::from_index(index).expect("index below 9")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn greedy_takes_the_most_probable_action() {
        let mut rng = Rng::seed_from_u64(0);
        let mut p = [0.1f32; 9];
        p[4] = 0.2;
        assert_eq!(ActionSelection::Greedy.choose(&p, &mut rng).index(), 4);
    }

    #[test]
    fn sampling_follows_the_probabilities() {
        let mut rng = Rng::seed_from_u64(0);
        let p = [0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5];
        let n = 10_000;
        let eights = (0..n)
            .filter(|_| ActionSelection::Sample.choose(&p, &mut rng).index() == 8)
            .count();
        assert!((eights as f64 / n as f64 - 0.5).abs() < 0.03, "{eights}");
        let mut zero = 0;
        for _ in 0..1000 {
            let a = ActionSelection::Sample.choose(&p, &mut rng).index();
            assert!(a == 0 || a == 8);
            zero += usize::from(a == 0);
        }
        assert!(zero > 0);
    }
}
