//! The world: the truth of a mission (UAV positions, targets, global stamps), its clock, and
//! what each UAV senses and who can talk to whom. It also scores the mission (docs/model.md §7).

use crate::config::MissionConfig;
use crate::geometry::{Action, Cell, Footprint, Grid};
use crate::maps::StampGrid;
use crate::metrics::EpisodeMetrics;
use crate::rng::{world_stream, Rng};
use crate::sensing::Sensing;
use crate::targets::Targets;
use rand::seq::index::sample;
use std::sync::Arc;

/// The mission's truth and clock.
#[derive(Clone, Debug)]
pub struct World {
    config: Arc<MissionConfig>,
    footprint: Arc<Footprint>,
    grid: Grid,
    step: u32,
    uav_cells: Vec<Cell>,
    rejected: Vec<bool>,
    sim: TargetSim,
    target_cells: Vec<Cell>,
    stamps: StampGrid,
    /// Per target: steps `1..=t` at which it was observed.
    observed_steps: Vec<u32>,
    /// Per target: whether it is observed at the current step.
    observed_now: Vec<bool>,
    /// Per UAV: the targets in its FOV at the current step, `(id, cell)` by id.
    fov_targets: Vec<Vec<(u16, Cell)>>,
    comm_range2: f64,
}

impl World {
    /// Resets a mission: UAVs on distinct uniform cells, then the targets (all from the world
    /// stream of `config.seed`), then the sensing of step 0.
    pub fn new(config: Arc<MissionConfig>, footprint: Arc<Footprint>) -> Self {
        let grid = Grid::of(&config);
        let (uav_cells, sim) = genesis(&config);
        let n = sim.targets.len();
        let mut world = Self {
            comm_range2: config.comm_range * config.comm_range,
            grid,
            step: 0,
            uav_cells,
            rejected: vec![false; config.uavs as usize],
            target_cells: vec![Cell::default(); n],
            sim,
            stamps: StampGrid::new(grid),
            observed_steps: vec![0; n],
            observed_now: vec![false; n],
            fov_targets: vec![Vec::new(); config.uavs as usize],
            config,
            footprint,
        };
        world.sense();
        world
    }

    /// The mission configuration.
    pub fn config(&self) -> &MissionConfig {
        &self.config
    }

    /// The current step.
    pub fn step(&self) -> u32 {
        self.step
    }

    /// Whether the mission has run all its steps.
    pub fn is_done(&self) -> bool {
        self.step >= self.config.steps
    }

    /// True UAV cells, by id.
    pub fn uav_cells(&self) -> &[Cell] {
        &self.uav_cells
    }

    /// Whether each UAV's last move was rejected (it would have left the grid).
    pub fn rejected(&self) -> &[bool] {
        &self.rejected
    }

    /// True target cells, by id.
    pub fn target_cells(&self) -> &[Cell] {
        &self.target_cells
    }

    /// The targets' continuous state.
    pub fn targets(&self) -> &Targets {
        &self.sim.targets
    }

    /// The global t_stamp map (union of all FOVs).
    pub fn stamps(&self) -> &StampGrid {
        &self.stamps
    }

    /// Whether each target is observed at the current step (O_t, eq. 1).
    pub fn observed_now(&self) -> &[bool] {
        &self.observed_now
    }

    /// Whether UAVs `i` and `j` can communicate now (`d < d_c`, strict).
    pub fn in_range(&self, i: usize, j: usize) -> bool {
        i != j && (self.uav_cells[i].dist2(self.uav_cells[j]) as f64) < self.comm_range2
    }

    /// Whether `j`'s maps reach `i` at this step: in range, and not lost by the lossy radio
    /// (docs/model.md §3.7). The draw depends only on the seed, the step and the pair, so any
    /// process, in any order, decides the same.
    pub fn link(&self, i: usize, j: usize) -> bool {
        if !self.in_range(i, j) {
            return false;
        }
        if self.config.link_loss == 0.0 {
            return true;
        }
        let d2 = self.uav_cells[i].dist2(self.uav_cells[j]) as f64;
        let loss = self.config.link_loss * d2 / self.comm_range2;
        let m = self.uav_cells.len() as u128;
        let draw = crate::rng::link_draw(
            self.config.seed,
            (u128::from(self.step) * m + i as u128) * m + j as u128,
        );
        draw >= loss
    }

    /// Advances one step (docs/model.md §2, steps 2-4): UAVs move, targets move, sensing.
    /// `actions[i]` is UAV `i`'s action; a move off the grid leaves it in place, flagged.
    pub fn advance(&mut self, actions: &[Action]) {
        self.advance_stamping(actions, |_, map, footprint, cell, t| {
            map.observe(footprint, cell, t, |_, _, _| {});
        });
    }

    /// [`World::advance`], each UAV's FOV stamped into the world's map by
    /// `stamp(uav, map, footprint, cell, step)`, which must stamp it as
    /// [`StampGrid::observe`] does and may stamp other maps in the same pass (the in-process
    /// mission stamps each agent's so).
    pub(crate) fn advance_stamping(
        &mut self,
        actions: &[Action],
        stamp: impl FnMut(usize, &mut StampGrid, &Footprint, Cell, u32),
    ) {
        self.move_uavs(actions);
        self.sim.step();
        self.step += 1;
        self.sense_stamping(stamp);
    }

    /// [`World::advance`] with the targets' next positions given (by a separate target
    /// simulation, e.g. `target_sim_node`) instead of simulated here: `positions[k]` is
    /// target `k`'s, each in `[0, C_L] x [0, C_W]`.
    pub fn advance_with_targets(&mut self, actions: &[Action], positions: &[(f64, f64)]) {
        assert_eq!(
            positions.len(),
            self.sim.targets.len(),
            "one position per target"
        );
        self.move_uavs(actions);
        for (k, &(x, y)) in positions.iter().enumerate() {
            self.sim.targets.x[k] = x;
            self.sim.targets.y[k] = y;
        }
        self.step += 1;
        self.sense();
    }

    fn move_uavs(&mut self, actions: &[Action]) {
        assert_eq!(actions.len(), self.uav_cells.len(), "one action per UAV");
        for (i, &a) in actions.iter().enumerate() {
            let next = a.apply(self.uav_cells[i]);
            self.rejected[i] = !self.grid.contains(next);
            if !self.rejected[i] {
                self.uav_cells[i] = next;
            }
        }
    }

    fn sense(&mut self) {
        self.sense_stamping(|_, map, footprint, cell, t| {
            map.observe(footprint, cell, t, |_, _, _| {});
        });
    }

    /// The sensing of the current step, each UAV's FOV stamped by `stamp` (as in
    /// [`Self::advance_stamping`]).
    fn sense_stamping(
        &mut self,
        mut stamp: impl FnMut(usize, &mut StampGrid, &Footprint, Cell, u32),
    ) {
        let t = self.step;
        for k in 0..self.sim.targets.len() {
            self.target_cells[k] = self.sim.targets.cell(k);
        }
        self.observed_now.fill(false);
        for (i, (&u, seen)) in self.uav_cells.iter().zip(&mut self.fov_targets).enumerate() {
            stamp(i, &mut self.stamps, &self.footprint, u, t);
            seen.clear();
            for (k, &c) in self.target_cells.iter().enumerate() {
                if self.footprint.covers(u, c) {
                    self.observed_now[k] = true;
                    seen.push((k as u16, c));
                }
            }
        }
        if t > 0 {
            for (n, &seen) in self.observed_steps.iter_mut().zip(&self.observed_now) {
                *n += u32::from(seen);
            }
        }
    }

    /// Fills `out` with what UAV `i` senses at the current step.
    pub fn sensing(&self, i: usize, out: &mut Sensing) {
        out.clear();
        out.step = self.step;
        let me = self.uav_cells[i];
        out.cell = me;
        out.targets.extend_from_slice(&self.fov_targets[i]);
        for (j, &c) in self.uav_cells.iter().enumerate() {
            if j == i {
                continue;
            }
            if self.footprint.covers(me, c) {
                out.uavs_in_fov.push((j as u16, c));
            }
            if self.in_range(i, j) {
                out.uavs_in_range.push((j as u16, c));
            }
        }
    }

    /// Writes every UAV's team view into `out` (`M` samples of `4 * side * side` floats, by
    /// id): what a centralised critic sees in training (docs/model.md §8, `--critic team`),
    /// never a policy. The whole grid in the world's frame, cell `(x, y)` in pixel
    /// `(x * side / C_L, y * side / C_W)`: plane 1 marks the UAV's own pixel, plane 2 holds
    /// the mean recency fraction `(t_stamp - 1) / t` of the global stamps over the pixel's
    /// cells (0 for a pixel without cells), planes 3 and 4 count the other UAVs and the
    /// targets in the pixel.
    pub fn write_team_views(&self, side: usize, out: &mut [f32]) {
        let plane = side * side;
        let m = self.uav_cells.len();
        assert_eq!(
            out.len(),
            m * 4 * plane,
            "team views must hold M x 4 x side x side"
        );
        let pixel = |c: Cell| {
            let px = c.x as usize * side / self.grid.length as usize;
            let py = c.y as usize * side / self.grid.width as usize;
            px * side + py
        };
        // The planes every UAV shares: recency means, and all UAVs and targets.
        let mut recency = vec![0.0f32; plane];
        let mut cells = vec![0u32; plane];
        let inv_t = if self.step == 0 {
            0.0
        } else {
            1.0 / self.step as f32
        };
        let w = self.grid.width as usize;
        let column: Vec<usize> = (0..w).map(|y| y * side / w).collect();
        for (x, row) in self.stamps.raw().chunks_exact(w).enumerate() {
            let px = x * side / self.grid.length as usize;
            for (&s, &py) in row.iter().zip(&column) {
                recency[px * side + py] += f32::from(s.saturating_sub(1)) * inv_t;
                cells[px * side + py] += 1;
            }
        }
        for (r, &n) in recency.iter_mut().zip(&cells) {
            if n > 0 {
                *r /= n as f32;
            }
        }
        let mut uavs = vec![0.0f32; plane];
        for &c in &self.uav_cells {
            uavs[pixel(c)] += 1.0;
        }
        let mut targets = vec![0.0f32; plane];
        for &c in &self.target_cells {
            targets[pixel(c)] += 1.0;
        }
        for (&own, o) in self.uav_cells.iter().zip(out.chunks_exact_mut(4 * plane)) {
            let (o1, rest) = o.split_at_mut(plane);
            let (o2, rest) = rest.split_at_mut(plane);
            let (o3, o4) = rest.split_at_mut(plane);
            o1.fill(0.0);
            o1[pixel(own)] = 1.0;
            o2.copy_from_slice(&recency);
            o3.copy_from_slice(&uavs);
            o3[pixel(own)] -= 1.0;
            o4.copy_from_slice(&targets);
        }
    }

    /// Running average observation rate eta_t = (1/(N t)) sum_j sum_{tau<=t} O_tau(v_j);
    /// 0 at t = 0 or without targets.
    pub fn running_eta(&self) -> f64 {
        let n = self.observed_steps.len();
        if self.step == 0 || n == 0 {
            return 0.0;
        }
        let total: u64 = self.observed_steps.iter().map(|&s| u64::from(s)).sum();
        total as f64 / (n as f64 * f64::from(self.step))
    }

    /// Global beta_t = sum t_stamp / (t C_L C_W); 0 at t = 0.
    pub fn running_beta(&self) -> f64 {
        if self.step == 0 {
            return 0.0;
        }
        self.stamps.step_sum() as f64 / (f64::from(self.step) * self.grid.cells() as f64)
    }

    /// The metrics of eqs. 2-5 over steps `1..=t` so far, normalised by `t` (all 0 at t = 0);
    /// at the last step they are [`World::metrics`].
    pub fn running_metrics(&self) -> EpisodeMetrics {
        EpisodeMetrics::from_counts(
            &self.observed_steps,
            self.step.max(1),
            self.stamps.step_sum(),
            self.grid.cells(),
        )
    }

    /// The metrics of eqs. 2-5 over steps `1..=t` so far, normalised by the mission length T.
    pub fn metrics(&self) -> EpisodeMetrics {
        EpisodeMetrics::from_counts(
            &self.observed_steps,
            self.config.steps,
            self.stamps.step_sum(),
            self.grid.cells(),
        )
    }
}

/// The targets of a mission and the world stream that moves them: what `target_sim_node` runs
/// on its own, and what [`World::advance`] runs inside the world. Both start from the same
/// stream position, after the UAVs' placement, so both produce the same positions.
#[derive(Clone, Debug)]
pub struct TargetSim {
    rng: Rng,
    targets: Targets,
    step: u32,
}

impl TargetSim {
    /// The targets of `config` at step 0.
    pub fn new(config: &MissionConfig) -> Self {
        genesis(config).1
    }

    /// Moves every target one step.
    pub fn step(&mut self) {
        self.targets.step(&mut self.rng);
        self.step += 1;
    }

    /// The step the positions belong to.
    pub fn current_step(&self) -> u32 {
        self.step
    }

    /// The targets' state.
    pub fn targets(&self) -> &Targets {
        &self.targets
    }
}

/// The world stream of `config.seed`: the UAVs on distinct uniform cells, then the targets.
fn genesis(config: &MissionConfig) -> (Vec<Cell>, TargetSim) {
    let grid = Grid::of(config);
    let mut rng = world_stream(config.seed);
    let uav_cells = sample(&mut rng, grid.cells(), config.uavs as usize)
        .into_iter()
        .map(|i| grid.cell(i))
        .collect();
    let targets = Targets::reset(config, &mut rng);
    (
        uav_cells,
        TargetSim {
            rng,
            targets,
            step: 0,
        },
    )
}
