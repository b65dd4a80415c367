//! The moving targets (docs/model.md §1): continuous positions, constant speeds, two motion
//! models.

use crate::config::{MissionConfig, TargetMotion};
use crate::geometry::{Cell, Grid};
use crate::rng::Rng;
use rand::Rng as _;
use std::f64::consts::TAU;

/// State of every target, as parallel arrays indexed by target id.
#[derive(Clone, Debug, PartialEq)]
pub struct Targets {
    grid: Grid,
    motion: TargetMotion,
    turn_probability: f64,
    /// Positions along x, in `[0, C_L]`.
    pub x: Vec<f64>,
    /// Positions along y, in `[0, C_W]`.
    pub y: Vec<f64>,
    /// Speeds, cells per step, drawn once at reset.
    pub speed: Vec<f64>,
    /// Headings, radians (`random_heading`: the current heading; `random_waypoint`: unused).
    heading: Vec<f64>,
    /// `heading[k].sin_cos()`, kept with the heading: a heading changes only at a turn or a
    /// reflection, so most steps need no sine and cosine.
    direction: Vec<(f64, f64)>,
    /// Current waypoint (`random_waypoint` only).
    pub waypoint: Vec<(f64, f64)>,
}

impl Targets {
    /// Places `cfg.targets` targets uniformly and draws their speeds and headings, in target
    /// order: x, y, speed, heading, then (waypoint model) the first waypoint.
    pub fn reset(cfg: &MissionConfig, rng: &mut Rng) -> Self {
        let grid = Grid::of(cfg);
        let n = cfg.targets as usize;
        let mut t = Targets {
            grid,
            motion: cfg.target_motion,
            turn_probability: cfg.turn_probability,
            x: Vec::with_capacity(n),
            y: Vec::with_capacity(n),
            speed: Vec::with_capacity(n),
            heading: Vec::with_capacity(n),
            direction: Vec::with_capacity(n),
            waypoint: Vec::with_capacity(n),
        };
        for _ in 0..n {
            t.x.push(rng.random::<f64>() * f64::from(grid.length));
            t.y.push(rng.random::<f64>() * f64::from(grid.width));
            t.speed.push(rng.random::<f64>() * cfg.target_speed_max);
            let heading = rng.random::<f64>() * TAU;
            t.heading.push(heading);
            t.direction.push(heading.sin_cos());
            let wp = match cfg.target_motion {
                TargetMotion::RandomHeading => (0.0, 0.0),
                TargetMotion::RandomWaypoint => t.draw_point(rng),
            };
            t.waypoint.push(wp);
        }
        t
    }

    fn draw_point(&self, rng: &mut Rng) -> (f64, f64) {
        (
            rng.random::<f64>() * f64::from(self.grid.length),
            rng.random::<f64>() * f64::from(self.grid.width),
        )
    }

    /// Number of targets.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// Whether there are no targets.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// The cell of target `k`: `(floor(x), floor(y))`, with the far border belonging to the
    /// last cell.
    pub fn cell(&self, k: usize) -> Cell {
        let cx = floor_i32(self.x[k]).min(self.grid.length - 1);
        let cy = floor_i32(self.y[k]).min(self.grid.width - 1);
        Cell::new(cx, cy)
    }

    /// Moves every target one step, in target order.
    pub fn step(&mut self, rng: &mut Rng) {
        for k in 0..self.len() {
            match self.motion {
                TargetMotion::RandomHeading => self.step_heading(k, rng),
                TargetMotion::RandomWaypoint => self.step_waypoint(k, rng),
            }
        }
    }

    /// The headings, radians (`random_heading` only).
    pub fn heading(&self) -> &[f64] {
        &self.heading
    }

    fn set_heading(&mut self, k: usize, heading: f64) {
        self.heading[k] = heading;
        self.direction[k] = heading.sin_cos();
    }

    fn step_heading(&mut self, k: usize, rng: &mut Rng) {
        if rng.random::<f64>() < self.turn_probability {
            self.set_heading(k, rng.random::<f64>() * TAU);
        }
        let (s, c) = self.direction[k];
        let (mut vx, mut vy) = (self.speed[k] * c, self.speed[k] * s);
        let x = reflect(self.x[k] + vx, f64::from(self.grid.length), &mut vx);
        let y = reflect(self.y[k] + vy, f64::from(self.grid.width), &mut vy);
        self.x[k] = x;
        self.y[k] = y;
        if (vx, vy) != (self.speed[k] * c, self.speed[k] * s) {
            self.set_heading(k, vy.atan2(vx).rem_euclid(TAU));
        }
    }

    fn step_waypoint(&mut self, k: usize, rng: &mut Rng) {
        let (wx, wy) = self.waypoint[k];
        let (dx, dy) = (wx - self.x[k], wy - self.y[k]);
        let d = dx.hypot(dy);
        if d <= self.speed[k] {
            self.x[k] = wx;
            self.y[k] = wy;
            self.waypoint[k] = self.draw_point(rng);
        } else {
            self.x[k] += dx / d * self.speed[k];
            self.y[k] += dy / d * self.speed[k];
        }
    }
}

/// Specular reflection of a coordinate into `[0, side]`, flipping the velocity component.
/// A step is shorter than one cell and sides are at least one cell, so one fold suffices.
fn reflect(p: f64, side: f64, v: &mut f64) -> f64 {
    if p < 0.0 {
        *v = -*v;
        -p
    } else if p > side {
        *v = -*v;
        2.0 * side - p
    } else {
        p
    }
}

/// `x.floor() as i32` for every `x` (NaN, infinities and the saturation at i32's bounds
/// included) without a call into the C library: the baseline x86-64 target has no rounding
/// instruction, and a target's cell is taken every step.
#[inline]
fn floor_i32(x: f64) -> i32 {
    let t = x as i32;
    t.saturating_sub(i32::from(f64::from(t) > x))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::world_stream;

    proptest::proptest! {
        /// The cell's floor equals `f64::floor` cast to i32, for every f64 and at the edges.
        #[test]
        fn floor_i32_is_the_floor_cast(x in proptest::num::f64::ANY) {
            proptest::prop_assert_eq!(floor_i32(x), x.floor() as i32);
        }
    }

    #[test]
    fn floor_i32_at_its_edges() {
        for x in [
            -0.0,
            0.0,
            -0.5,
            0.5,
            -1.0,
            1.0,
            49.999_999_999,
            -1e-300,
            2147483647.5,
            2147483648.0,
            -2147483648.0,
            -2147483648.5,
            -1e10,
            1e10,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ] {
            assert_eq!(floor_i32(x), x.floor() as i32, "{x}");
        }
    }

    #[test]
    fn targets_stay_on_the_grid_and_respect_their_speed() {
        for motion in [TargetMotion::RandomHeading, TargetMotion::RandomWaypoint] {
            let cfg = MissionConfig {
                grid_length: 7,
                grid_width: 3,
                targets: 20,
                target_motion: motion,
                target_speed_max: 0.9,
                ..MissionConfig::default()
            };
            let mut rng = world_stream(3);
            let mut t = Targets::reset(&cfg, &mut rng);
            let g = Grid::of(&cfg);
            for _ in 0..2000 {
                let before: Vec<_> = (0..t.len()).map(|k| (t.x[k], t.y[k])).collect();
                t.step(&mut rng);
                for (k, &(bx, by)) in before.iter().enumerate() {
                    assert!(g.contains(t.cell(k)), "{motion:?} target {k} left the grid");
                    let moved = (t.x[k] - bx).hypot(t.y[k] - by);
                    assert!(
                        moved <= t.speed[k] + 1e-9,
                        "{motion:?} target {k} moved {moved}"
                    );
                    assert!(t.speed[k] < 0.9);
                }
            }
        }
    }

    #[test]
    fn reflection_is_specular() {
        let mut v = -0.3;
        assert!((reflect(-0.1, 5.0, &mut v) - 0.1).abs() < 1e-12);
        assert_eq!(v, 0.3);
        let mut v = 0.4;
        assert!((reflect(5.25, 5.0, &mut v) - 4.75).abs() < 1e-12);
        assert_eq!(v, -0.4);
    }
}
