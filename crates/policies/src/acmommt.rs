//! A-CMOMMT (weighted local force vectors, Parker 2002) and P-CMOMMT (its entropy-weighted
//! variant, Ding et al. 2006) as `docs/baselines.md` (§3, §4) reads them. Both use the UAV's own
//! sensing only: no communication, so the communication range has no effect on them.

use argus_core::{Action, AgentView, Cell, MissionConfig, Policy, Rng};
use rand::Rng as _;
use std::collections::BTreeMap;
use std::f64::consts::TAU;

/// Force-field parameters (cells). Defaults as in docs/baselines.md §3.1, for `d_s = 5`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CmommtParams {
    /// Below this distance a target repels (too close).
    pub do1: f64,
    /// From here to `do3` the attraction is full.
    pub do2: f64,
    /// Attraction starts to fade (the sensing range).
    pub do3: f64,
    /// Predictive tracking range: beyond it a target exerts no force.
    pub dpr: f64,
    /// Full repulsion from another UAV below this distance.
    pub dr1: f64,
    /// No repulsion beyond this distance.
    pub dr2: f64,
    /// Weight of a target that a closer UAV in view also observes.
    pub shared_weight: f64,
    /// Velocity smoothing factor: `v <- (1 - a) v + a delta`.
    pub smoothing: f64,
    /// Longest time (steps) an unseen target is still predicted.
    pub prediction_horizon: u32,
    /// Below this force magnitude the UAV stays.
    pub min_force: f64,
}

impl Default for CmommtParams {
    fn default() -> Self {
        Self {
            do1: 0.8,
            do2: 1.6,
            do3: 5.0,
            dpr: 6.0,
            dr1: 2.5,
            dr2: 4.0,
            shared_weight: 0.25,
            smoothing: 0.5,
            prediction_horizon: 10,
            min_force: 0.1,
        }
    }
}

impl CmommtParams {
    /// The defaults with every distance scaled by `d_s / 5` (so `do3 = d_s`).
    pub fn for_config(config: &MissionConfig) -> Self {
        let d = Self::default();
        let s = config.sensing_range / 5.0;
        Self {
            do1: d.do1 * s,
            do2: d.do2 * s,
            do3: config.sensing_range,
            dpr: d.dpr * s,
            dr1: d.dr1 * s,
            dr2: d.dr2 * s,
            ..d
        }
    }

    /// Attraction to a target at distance `d` (positive = towards it).
    pub fn attraction(&self, d: f64) -> f64 {
        if d <= self.do1 {
            -1.0 + d / self.do1
        } else if d <= self.do2 {
            (d - self.do1) / (self.do2 - self.do1)
        } else if d <= self.do3 {
            1.0
        } else if d <= self.dpr {
            1.0 - (d - self.do3) / (self.dpr - self.do3)
        } else {
            0.0
        }
    }

    /// Repulsion from another UAV at distance `d` (negative = away from it).
    pub fn repulsion(&self, d: f64) -> f64 {
        if d <= self.dr1 {
            -1.0
        } else if d <= self.dr2 {
            -1.0 + (d - self.dr1) / (self.dr2 - self.dr1)
        } else {
            0.0
        }
    }
}

/// What a UAV remembers of one target it has seen itself.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Track {
    cell: Cell,
    velocity: (f64, f64),
    last_seen: u32,
    /// Steps the target was in this UAV's own FOV (P-CMOMMT's n_ik).
    watched: u32,
}

/// A-CMOMMT, or P-CMOMMT when `prioritise` is set.
#[derive(Clone, Debug)]
pub struct Cmommt {
    params: CmommtParams,
    prioritise: bool,
    tracks: BTreeMap<u16, Track>,
    goal: Option<Cell>,
}

impl Cmommt {
    /// A-CMOMMT.
    pub fn a_cmommt(params: CmommtParams) -> Self {
        Self {
            params,
            prioritise: false,
            tracks: BTreeMap::new(),
            goal: None,
        }
    }

    /// P-CMOMMT: A-CMOMMT weights times entropy-based priorities.
    pub fn p_cmommt(params: CmommtParams) -> Self {
        Self {
            prioritise: true,
            ..Self::a_cmommt(params)
        }
    }

    fn remember(&mut self, view: &AgentView<'_>) {
        let t = view.step();
        let a = self.params.smoothing;
        for &(k, cell) in &view.sensing.targets {
            let track = self.tracks.entry(k).or_insert(Track {
                cell,
                velocity: (0.0, 0.0),
                last_seen: t,
                watched: 0,
            });
            let gap = f64::from(t - track.last_seen);
            if gap > 0.0 {
                let delta = (
                    f64::from(cell.x - track.cell.x) / gap,
                    f64::from(cell.y - track.cell.y) / gap,
                );
                track.velocity = (
                    (1.0 - a) * track.velocity.0 + a * delta.0,
                    (1.0 - a) * track.velocity.1 + a * delta.1,
                );
            }
            track.cell = cell;
            track.last_seen = t;
            track.watched += 1;
        }
    }

    /// P-CMOMMT priorities over every target this UAV has seen (1 for all in A-CMOMMT).
    fn priority(&self, k: u16) -> f64 {
        if !self.prioritise || self.tracks.len() <= 1 {
            return 1.0;
        }
        let total: f64 = self
            .tracks
            .values()
            .map(|tr| f64::from(tr.watched + 1))
            .sum();
        let info = |tr: &Track| -(f64::from(tr.watched + 1) / total).ln();
        let max = self.tracks.values().map(info).fold(0.0, f64::max);
        if max <= 0.0 {
            1.0
        } else {
            info(&self.tracks[&k]) / max
        }
    }
}

fn unit(from: (f64, f64), to: (f64, f64)) -> (f64, f64, f64) {
    let (dx, dy) = (to.0 - from.0, to.1 - from.1);
    let d = dx.hypot(dy);
    if d == 0.0 {
        (0.0, 0.0, 0.0)
    } else {
        (dx / d, dy / d, d)
    }
}

fn point(c: Cell) -> (f64, f64) {
    (f64::from(c.x), f64::from(c.y))
}

impl Policy for Cmommt {
    fn act(&mut self, view: &AgentView<'_>, rng: &mut Rng) -> Action {
        self.remember(view);
        let p = self.params;
        let t = view.step();
        let me = point(view.cell());
        let (mut fx, mut fy) = (0.0, 0.0);
        let mut max_weight: f64 = 0.0;
        let mut any_target = false;
        for (&k, tr) in &self.tracks {
            let age = t - tr.last_seen;
            if age > p.prediction_horizon {
                continue;
            }
            let pos = (
                f64::from(tr.cell.x) + tr.velocity.0 * f64::from(age),
                f64::from(tr.cell.y) + tr.velocity.1 * f64::from(age),
            );
            let (ux, uy, d) = unit(me, pos);
            if age > 0 && d > p.dpr {
                continue;
            }
            any_target = true;
            // Overlap reduction: a closer UAV in view that also has the target in its FOV
            // keeps it (ties to the lower id).
            let shared = view.sensing.uavs_in_fov.iter().any(|&(j, c)| {
                let dj = unit(point(c), pos).2;
                let covers = view
                    .footprint
                    .contains((pos.0.floor() as i32) - c.x, (pos.1.floor() as i32) - c.y);
                covers && (dj < d || (dj == d && j < view.id))
            });
            let w = if shared { p.shared_weight } else { 1.0 } * self.priority(k);
            max_weight = max_weight.max(w);
            let f = w * p.attraction(d);
            fx += f * ux;
            fy += f * uy;
        }
        for &(_, c) in &view.sensing.uavs_in_fov {
            let (mut ux, mut uy, d) = unit(me, point(c));
            if d == 0.0 {
                let a = rng.random::<f64>() * TAU;
                (ux, uy) = (a.cos(), a.sin());
            }
            let f = p.repulsion(d);
            fx += f * ux;
            fy += f * uy;
        }
        let here = view.cell();
        let goal = match self.goal {
            Some(g) if here.dist2(g) > 1 => g,
            _ => {
                let grid = view.grid();
                Cell::new(
                    rng.random_range(0..grid.length),
                    rng.random_range(0..grid.width),
                )
            }
        };
        self.goal = Some(goal);
        let s = if any_target { 1.0 - max_weight } else { 1.0 };
        let (gx, gy, _) = unit(me, point(goal));
        fx += s * gx;
        fy += s * gy;
        best_move(view, fx, fy, p.min_force).unwrap_or(Action::STAY)
    }
}

/// The valid move whose unit direction has the largest positive dot product with `(fx, fy)`;
/// `None` if the force is weaker than `min_force` or no move points along it.
pub fn best_move(view: &AgentView<'_>, fx: f64, fy: f64, min_force: f64) -> Option<Action> {
    if fx.hypot(fy) < min_force {
        return None;
    }
    let mut best = None;
    let mut best_dot = 0.0;
    for a in view.valid_actions().filter(|&a| a != Action::STAY) {
        let (dx, dy) = a.delta();
        let n = f64::from(dx * dx + dy * dy).sqrt();
        let dot = (f64::from(dx) * fx + f64::from(dy) * fy) / n;
        if dot > best_dot {
            best_dot = dot;
            best = Some(a);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn force_profiles_match_the_spec() {
        let p = CmommtParams::default();
        assert_eq!(p.attraction(0.0), -1.0);
        assert!((p.attraction(0.4) + 0.5).abs() < 1e-12);
        assert!((p.attraction(1.2) - 0.5).abs() < 1e-12);
        assert_eq!(p.attraction(3.0), 1.0);
        assert!((p.attraction(5.5) - 0.5).abs() < 1e-12);
        assert_eq!(p.attraction(6.5), 0.0);
        assert_eq!(p.repulsion(2.0), -1.0);
        assert!((p.repulsion(3.25) + 0.5).abs() < 1e-12);
        assert_eq!(p.repulsion(4.5), 0.0);
    }

    #[test]
    fn scaling_keeps_do3_at_the_sensing_range() {
        let cfg = MissionConfig {
            sensing_range: 10.0,
            ..MissionConfig::default()
        };
        let p = CmommtParams::for_config(&cfg);
        assert_eq!(p.do3, 10.0);
        assert!((p.dpr - 12.0).abs() < 1e-12 && (p.dr2 - 8.0).abs() < 1e-12);
    }
}
