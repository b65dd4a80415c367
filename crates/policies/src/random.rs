//! The Random baseline (`docs/baselines.md` §2, Random).

use argus_core::{Action, AgentView, Cell, Policy, Rng};
use rand::Rng as _;

/// A uniform action among those that keep the UAV on the grid, each step.
#[derive(Clone, Copy, Debug, Default)]
pub struct RandomIid;

impl Policy for RandomIid {
    fn act(&mut self, view: &AgentView<'_>, rng: &mut Rng) -> Action {
        let mut valid = [Action::STAY; Action::COUNT];
        let mut n = 0;
        for a in view.valid_actions() {
            valid[n] = a;
            n += 1;
        }
        valid[rng.random_range(0..n)]
    }
}

/// Fly 8-connected towards a uniform random cell; on arrival draw a new one.
#[derive(Clone, Copy, Debug, Default)]
pub struct RandomWaypoint {
    goal: Option<Cell>,
}

impl Policy for RandomWaypoint {
    fn act(&mut self, view: &AgentView<'_>, rng: &mut Rng) -> Action {
        let here = view.cell();
        let grid = view.grid();
        let goal = match self.goal {
            Some(g) if g != here => g,
            _ => Cell::new(
                rng.random_range(0..grid.length),
                rng.random_range(0..grid.width),
            ),
        };
        self.goal = Some(goal);
        step_towards(here, goal)
    }
}

/// The 8-connected move from `from` that reduces both coordinate gaps to `to` (stay if equal).
/// It never leaves the grid when `to` is on it.
pub fn step_towards(from: Cell, to: Cell) -> Action {
    Action::from_delta((to.x - from.x).signum(), (to.y - from.y).signum())
        .expect("signum deltas are moves")
}
