//! PAMTS (profit-driven adaptive moving-target search, Li et al. 2019) as
//! `docs/baselines.md` (§5) reads it. It assumes the number of targets N is known, and uses what
//! comes from neighbours in communication range: their merged maps and their positions.

use crate::random::step_towards;
use argus_core::config::SIGHTING_AGE_LIMIT;
use argus_core::{Action, AgentView, Cell, Policy, Rng};
use rand::Rng as _;

/// PAMTS parameters. Defaults as in docs/baselines.md §5.1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PamtsParams {
    /// Oldest sighting age (steps) that still makes a target owned and profitable.
    pub max_age: u32,
    /// Growth of a target's uncertainty radius per step of age.
    pub radius_per_age: f64,
    /// Steps after which a cell's exploration profit is full again.
    pub revisit_period: f64,
    /// Distance cost per cell between the UAV and a candidate cell.
    pub distance_cost: f64,
    /// Side of the square window of candidate cells around the UAV (odd).
    pub window: i32,
}

impl Default for PamtsParams {
    fn default() -> Self {
        Self {
            max_age: SIGHTING_AGE_LIMIT,
            radius_per_age: 0.5,
            revisit_period: 50.0,
            distance_cost: 0.01,
            window: 21,
        }
    }
}

impl PamtsParams {
    /// Exploration weight w_E from the owned targets seen this step and r = N / M.
    pub fn exploration_weight(&self, owned_seen: usize, ratio: f64) -> f64 {
        let k = owned_seen as f64;
        if k >= ratio {
            0.0
        } else if k >= 0.75 * ratio {
            0.25
        } else if k >= 0.5 * ratio {
            0.5
        } else if k >= 0.25 * ratio {
            0.75
        } else {
            0.8
        }
    }

    /// g(d; r): the profit shape around a target's last cell.
    pub fn target_shape(&self, d: f64, r: f64, sensing_range: f64) -> f64 {
        if d <= 1.0 + r {
            1.0
        } else if d <= sensing_range + r {
            1.0 - (2.0 / 3.0) * (d - 1.0 - r) / (sensing_range - 1.0)
        } else {
            0.0
        }
    }
}

/// One PAMTS UAV. It keeps no state of its own: its stamp map and target table are the
/// agent's merged maps.
#[derive(Clone, Debug, Default)]
pub struct Pamts {
    params: PamtsParams,
    /// Scratch: owned targets `(last cell, age)`.
    owned: Vec<(Cell, u32)>,
}

impl Pamts {
    /// A PAMTS UAV.
    pub fn new(params: PamtsParams) -> Self {
        Self {
            params,
            owned: Vec::new(),
        }
    }
}

impl Policy for Pamts {
    fn act(&mut self, view: &AgentView<'_>, rng: &mut Rng) -> Action {
        let p = self.params;
        let t = view.step();
        let me = view.cell();
        let cfg = view.config;
        let neighbours = &view.sensing.uavs_in_range;
        // 1. Ownership: the closest UAV among me and my neighbours (ties to the lower id).
        self.owned.clear();
        let mut owned_seen = 0;
        for k in 0..view.knowledge.targets().ids() as u16 {
            let Some(s) = view.knowledge.targets().newest(k, t) else {
                continue;
            };
            let age = t - s.step;
            if age > p.max_age {
                continue;
            }
            let mine = (view.id, me.dist2(s.cell));
            let owner =
                neighbours
                    .iter()
                    .map(|&(j, c)| (j, c.dist2(s.cell)))
                    .fold(mine, |best, cand| {
                        if (cand.1, cand.0) < (best.1, best.0) {
                            cand
                        } else {
                            best
                        }
                    });
            if owner.0 == view.id {
                self.owned.push((s.cell, age));
                owned_seen += usize::from(age == 0);
            }
        }
        // 2. Exploration weight.
        let ratio = f64::from(cfg.targets) / f64::from(cfg.uavs);
        let w_e = p.exploration_weight(owned_seen, ratio);
        // 3-5. Best cell of the window.
        let grid = view.grid();
        let half = p.window / 2;
        let mut best = f64::NEG_INFINITY;
        let mut best_profit = 0.0;
        let mut best_cell = me;
        let mut ties = 0u32;
        for x in (me.x - half).max(0)..=(me.x + half).min(grid.length - 1) {
            for y in (me.y - half).max(0)..=(me.y + half).min(grid.width - 1) {
                let c = Cell::new(x, y);
                let p_t: f64 = self
                    .owned
                    .iter()
                    .map(|&(l, age)| {
                        let a = f64::from(age);
                        let s = (1.0 - a / f64::from(p.max_age)).max(0.0);
                        s * p.target_shape(c.dist(l), p.radius_per_age * a, cfg.sensing_range)
                    })
                    .sum();
                let in_neighbour_fov = neighbours.iter().any(|&(_, n)| view.footprint.covers(n, c));
                let p_e = if in_neighbour_fov {
                    0.0
                } else {
                    match view.knowledge.cells().last_seen(c) {
                        None => 1.0,
                        Some(s) => (f64::from(t - s) / p.revisit_period).min(1.0),
                    }
                };
                let profit = p_t + w_e * p_e;
                let score = profit - p.distance_cost * c.dist(me);
                if score > best {
                    best = score;
                    best_cell = c;
                    best_profit = profit;
                    ties = 1;
                } else if score == best {
                    // Uniform choice among equal scores (reservoir sampling).
                    ties += 1;
                    if rng.random_range(0..ties) == 0 {
                        best_cell = c;
                        best_profit = profit;
                    }
                }
            }
        }
        if best_cell == me || best_profit <= 0.0 {
            Action::STAY
        } else {
            step_towards(me, best_cell)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exploration_weight_steps() {
        let p = PamtsParams::default();
        // N = 10, M = 5: r = 2.
        assert_eq!(p.exploration_weight(2, 2.0), 0.0);
        assert_eq!(p.exploration_weight(1, 2.0), 0.5);
        assert_eq!(p.exploration_weight(0, 2.0), 0.8);
        assert_eq!(p.exploration_weight(3, 4.0), 0.25);
        assert_eq!(p.exploration_weight(1, 4.0), 0.75);
    }

    #[test]
    fn target_shape_by_hand() {
        let p = PamtsParams::default();
        assert_eq!(p.target_shape(1.0, 0.0, 5.0), 1.0);
        // d = 3, r = 0, d_s = 5: 1 - (2/3) * 2/4 = 2/3.
        assert!((p.target_shape(3.0, 0.0, 5.0) - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(p.target_shape(5.5, 0.0, 5.0), 0.0);
        assert_eq!(p.target_shape(2.0, 1.0, 5.0), 1.0);
    }
}
