//! Mission configuration (docs/model.md §1, §6) and its validation.
//!
//! A configuration is parsed once (the CLI reads TOML into [`MissionConfig`] with unknown keys
//! rejected) and validated once with [`MissionConfig::validate`]; every other part of the crate
//! may then rely on its invariants.

use serde::{Deserialize, Serialize};

/// Largest grid side accepted. Cell indices fit in `u32` with a wide margin.
pub const MAX_GRID_SIDE: u32 = 4096;
/// Largest mission length: a map stores `step + 1` in a `u16`.
pub const MAX_STEPS: u32 = u16::MAX as u32 - 1;
/// Largest number of UAVs (ids travel as `u16`).
pub const MAX_UAVS: u32 = 1024;
/// Largest number of targets (ids travel as `u16`).
pub const MAX_TARGETS: u32 = 4096;
/// The most memory a mission's maps may need ([`MissionConfig::memory_estimate`]).
pub const MAX_MISSION_BYTES: u64 = 8 << 30;
/// Largest `view_reach`: a foveal crop reads `(2 view_reach + 1)^2` cells per UAV and step.
pub const MAX_VIEW_REACH: u32 = 256;

fn is_zero(v: &u32) -> bool {
    *v == 0
}

/// Field of view shape (docs/model.md §1, switch `fov`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum FovShape {
    /// Cells with Euclidean distance `<= d_s` (81 cells at `d_s = 5`).
    #[default]
    Disc,
    /// Cells with Chebyshev distance `<= floor(d_s)` (11 x 11 at `d_s = 5`).
    Square,
}

/// Target motion model (docs/model.md §1, switch `target_motion`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum TargetMotion {
    /// Constant speed, a new uniform heading with probability `turn_probability` per step,
    /// specular reflection at the borders.
    #[default]
    RandomHeading,
    /// Fly straight at constant speed to a uniform random point; draw a new one on arrival.
    RandomWaypoint,
}

/// Reward weights lambda_1..lambda_5 of eqs. 29 and 31 (docs/model.md §6).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardWeights {
    /// Weight of the local tracking term l_r1.
    pub local_tracking: f64,
    /// Weight of the global tracking term g_r1.
    pub global_tracking: f64,
    /// Weight of the history tracking term h_r1.
    pub history_tracking: f64,
    /// Weight of the local exploration term l_r2.
    pub local_exploration: f64,
    /// Weight of the global exploration term g_r2.
    pub global_exploration: f64,
    /// Weight of the proximity penalty r3 (the paper: 1, fixed).
    #[serde(skip_serializing_if = "is_one")]
    pub proximity: f64,
    /// Which UAVs near a target earn its share of l_r1 (docs/model.md §6).
    #[serde(default, skip_serializing_if = "TrackingCredit::is_each")]
    pub tracking_credit: TrackingCredit,
}

fn is_one(v: &f64) -> bool {
    *v == 1.0
}

/// Which of the UAVs within d_s of a target earn its term of l_r1 (docs/model.md §6, key
/// `reward.tracking_credit`). Only `each` is the paper's.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum TrackingCredit {
    /// Every one, in full (the paper).
    #[default]
    Each,
    /// Every one, the term divided by their number.
    Shared,
    /// The nearest only (the term divided among those tied nearest).
    Nearest,
}

impl TrackingCredit {
    fn is_each(&self) -> bool {
        *self == Self::Each
    }
}

impl Default for RewardWeights {
    fn default() -> Self {
        Self {
            local_tracking: 0.6,
            global_tracking: 0.2,
            history_tracking: 0.2,
            local_exploration: 0.7,
            global_exploration: 0.3,
            proximity: 1.0,
            tracking_credit: TrackingCredit::Each,
        }
    }
}

/// Everything that defines a mission. Defaults are the paper's (docs/model.md §1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MissionConfig {
    /// C_L: cells along x.
    pub grid_length: u32,
    /// C_W: cells along y.
    pub grid_width: u32,
    /// M: number of UAVs.
    pub uavs: u32,
    /// N: number of targets (unknown to the UAVs' learned policy).
    pub targets: u32,
    /// T: mission length in steps.
    pub steps: u32,
    /// d_s: sensing range in cells.
    pub sensing_range: f64,
    /// d_c: communication range in cells (strict `<`; 0 means never).
    pub comm_range: f64,
    /// Lossy radio (an extension, docs/model.md §3.7): the probability that a map exchange
    /// between two UAVs in range is lost at a step, at distance d_c; it falls with the square
    /// of the distance to 0 at distance 0. 0 (the default): no loss.
    pub link_loss: f64,
    /// Whether MU also records the other UAVs in the UAV's own FOV (an extension, docs/model.md
    /// §3.3), not only those within d_c (eq. 13). `true` (the default) changes nothing while
    /// the FOV lies inside communication range (d_c = 10 > d_s = 5, the paper's defaults);
    /// below that, a UAV no longer ignores the UAVs its own sensor sees.
    pub mu_from_fov: bool,
    /// t_U: decay period of the other-UAV map.
    pub uav_decay: u32,
    /// t_T: decay period of the target map.
    pub target_decay: u32,
    /// C_input: side of the observation crop (odd).
    pub crop: u32,
    /// How many cells the observation crop reaches from its centre (an extension,
    /// docs/model.md §4): 0 (the default) is `crop / 2`, the paper's crop of one cell per
    /// pixel; beyond, the crop keeps its side and its outer pixels cover blocks of cells.
    #[serde(skip_serializing_if = "is_zero")]
    pub view_reach: u32,
    /// Upper bound of the uniform target speed, cells per step (UAVs fly 1).
    pub target_speed_max: f64,
    /// Probability per step that a `random_heading` target draws a new heading.
    pub turn_probability: f64,
    /// Field of view shape.
    pub fov: FovShape,
    /// Target motion model.
    pub target_motion: TargetMotion,
    /// Reward weights (eqs. 29 and 31).
    pub reward: RewardWeights,
    /// Mission seed: every random choice of an episode flows from it.
    pub seed: u64,
}

impl Default for MissionConfig {
    fn default() -> Self {
        Self {
            grid_length: 50,
            grid_width: 50,
            uavs: 5,
            targets: 10,
            steps: 200,
            sensing_range: 5.0,
            comm_range: 10.0,
            link_loss: 0.0,
            mu_from_fov: true,
            uav_decay: 5,
            target_decay: 8,
            crop: 21,
            view_reach: 0,
            target_speed_max: 0.5,
            turn_probability: 0.05,
            fov: FovShape::Disc,
            target_motion: TargetMotion::RandomHeading,
            reward: RewardWeights::default(),
            seed: 0,
        }
    }
}

/// A configuration value outside its allowed range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid configuration: `{field}` = {value}: {allowed}")]
pub struct ConfigError {
    /// The offending key, as written in a scenario file.
    pub field: &'static str,
    /// The value that was given.
    pub value: String,
    /// What would have been accepted.
    pub allowed: String,
}

/// `Err` naming `field`, `value` and what is allowed unless `ok`. The value is shown as Rust
/// reads it back (`1e300`, not three hundred digits; `NaN`; `2.0`).
fn check<T: std::fmt::Debug>(
    ok: bool,
    field: &'static str,
    value: T,
    allowed: impl FnOnce() -> String,
) -> Result<(), ConfigError> {
    if ok {
        Ok(())
    } else {
        Err(ConfigError {
            field,
            value: format!("{value:?}"),
            allowed: allowed(),
        })
    }
}

impl MissionConfig {
    /// How many cells the observation crop reaches from its centre (`view_reach`, or
    /// `crop / 2` when it is 0).
    pub fn view_reach(&self) -> u32 {
        if self.view_reach == 0 {
            self.crop / 2
        } else {
            self.view_reach
        }
    }

    /// Checks every field against its allowed range; the first violation is returned.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let side = 1..=MAX_GRID_SIDE;
        check(
            side.contains(&self.grid_length),
            "grid_length",
            self.grid_length,
            || format!("must be in 1..={MAX_GRID_SIDE}"),
        )?;
        check(
            side.contains(&self.grid_width),
            "grid_width",
            self.grid_width,
            || format!("must be in 1..={MAX_GRID_SIDE}"),
        )?;
        let cells = u64::from(self.grid_length) * u64::from(self.grid_width);
        let max_uavs = u64::from(MAX_UAVS).min(cells);
        check(
            self.uavs >= 1 && u64::from(self.uavs) <= max_uavs,
            "uavs",
            self.uavs,
            || {
                format!(
                    "must be in 1..={max_uavs} (UAVs start on distinct cells; at most {MAX_UAVS})"
                )
            },
        )?;
        check(self.targets <= MAX_TARGETS, "targets", self.targets, || {
            format!("must be in 0..={MAX_TARGETS}")
        })?;
        check(
            (1..=MAX_STEPS).contains(&self.steps),
            "steps",
            self.steps,
            || format!("must be in 1..={MAX_STEPS}"),
        )?;
        let smaller_side = f64::from(self.grid_length.min(self.grid_width));
        check(
            self.sensing_range.is_finite()
                && self.sensing_range > 0.0
                && self.sensing_range <= smaller_side,
            "sensing_range",
            self.sensing_range,
            || format!("must be in (0, {smaller_side}] (the grid's smaller side)"),
        )?;
        check(
            self.comm_range.is_finite() && self.comm_range >= 0.0,
            "comm_range",
            self.comm_range,
            || "must be a finite number >= 0".into(),
        )?;
        check(
            (1..=MAX_STEPS).contains(&self.uav_decay),
            "uav_decay",
            self.uav_decay,
            || format!("must be in 1..={MAX_STEPS}"),
        )?;
        check(
            (1..=MAX_STEPS).contains(&self.target_decay),
            "target_decay",
            self.target_decay,
            || format!("must be in 1..={MAX_STEPS}"),
        )?;
        check(
            self.crop >= 1 && self.crop % 2 == 1 && self.crop <= 2 * MAX_GRID_SIDE + 1,
            "crop",
            self.crop,
            || format!("must be odd and in 1..={}", 2 * MAX_GRID_SIDE + 1),
        )?;
        let half = self.crop / 2;
        check(
            self.view_reach == 0
                || (half >= 1 && (half..=MAX_VIEW_REACH.max(half)).contains(&self.view_reach)),
            "view_reach",
            self.view_reach,
            || {
                if half == 0 {
                    "must be 0 with crop = 1".into()
                } else {
                    format!(
                        "must be 0 (crop / 2) or in {half}..={} (crop / 2 to {MAX_VIEW_REACH} cells)",
                        MAX_VIEW_REACH.max(half)
                    )
                }
            },
        )?;
        check(
            self.target_speed_max.is_finite()
                && self.target_speed_max >= 0.0
                && self.target_speed_max < 1.0,
            "target_speed_max",
            self.target_speed_max,
            || "must be in [0, 1) (below the UAV speed of 1 cell per step)".into(),
        )?;
        check(
            (0.0..=1.0).contains(&self.turn_probability),
            "turn_probability",
            self.turn_probability,
            || "must be in [0, 1]".into(),
        )?;
        check(
            (0.0..=1.0).contains(&self.link_loss),
            "link_loss",
            self.link_loss,
            || "must be in [0, 1]".into(),
        )?;
        let weights = [
            ("reward.local_tracking", self.reward.local_tracking),
            ("reward.global_tracking", self.reward.global_tracking),
            ("reward.history_tracking", self.reward.history_tracking),
            ("reward.local_exploration", self.reward.local_exploration),
            ("reward.global_exploration", self.reward.global_exploration),
            ("reward.proximity", self.reward.proximity),
        ];
        for (field, w) in weights {
            check(w.is_finite(), field, w, || "must be a finite number".into())?;
        }
        let need = self.memory_estimate();
        check(
            need <= MAX_MISSION_BYTES,
            "uavs, grid_length, grid_width, targets, uav_decay, target_decay",
            format!(
                "{} UAVs, {} x {} cells, {} targets, decays {} and {}",
                self.uavs,
                self.grid_length,
                self.grid_width,
                self.targets,
                self.uav_decay,
                self.target_decay
            ),
            || {
                format!(
                    "need about {:.1} GiB for the maps, at most {} GiB: fewer UAVs, a smaller \
                     grid or shorter decays",
                    need as f64 / f64::from(1u32 << 30),
                    MAX_MISSION_BYTES >> 30
                )
            },
        )?;
        Ok(())
    }

    /// Bytes the maps of one in-process mission need, roughly: every UAV's maps and the relay's
    /// mirror of them (MC as `u16` stamps in tiles with versions, MU and MT as sighting
    /// tables of `sighting_window` rows), and the world's global stamps. A distributed mission
    /// spreads the same over its processes.
    pub fn memory_estimate(&self) -> u64 {
        let side = crate::maps::TILE as u32;
        let tiles =
            u64::from(self.grid_length.div_ceil(side)) * u64::from(self.grid_width.div_ceil(side));
        let mc = tiles * (crate::maps::TILE_CELLS as u64 * 2 + 4);
        let window = u64::from(self.sighting_window());
        let table = |ids: u64| window * (8 + 8 * ids.div_ceil(64).max(1) + 8 * ids);
        let knowledge = mc + table(u64::from(self.uavs)) + table(u64::from(self.targets));
        (2 * u64::from(self.uavs) + 1) * knowledge
    }

    /// Number of cells, C_L * C_W.
    pub fn cells(&self) -> usize {
        self.grid_length as usize * self.grid_width as usize
    }

    /// Steps a sighting stays useful to any reader: the MU and MT decay periods, and the
    /// 10-step age window that PAMTS and A-CMOMMT use for remembered targets.
    pub fn sighting_window(&self) -> u32 {
        self.uav_decay
            .max(self.target_decay)
            .max(SIGHTING_AGE_LIMIT + 1)
    }
}

/// Oldest sighting age (steps) the baselines of `docs/baselines.md` still act on.
pub const SIGHTING_AGE_LIMIT: u32 = 10;

#[cfg(test)]
mod tests {
    use super::*;

    fn err(f: impl FnOnce(&mut MissionConfig)) -> ConfigError {
        let mut c = MissionConfig::default();
        f(&mut c);
        c.validate().expect_err("must be rejected")
    }

    #[test]
    fn defaults_are_valid() {
        MissionConfig::default().validate().unwrap();
    }

    #[test]
    fn bad_values_are_shown_as_written() {
        let shown = |f: fn(&mut MissionConfig)| err(f).to_string();
        assert!(shown(|c| c.sensing_range = 1e300)
            .contains("`sensing_range` = 1e300: must be in (0, 50]"));
        assert!(shown(|c| c.comm_range = f64::NAN).contains("`comm_range` = NaN:"));
        assert!(shown(|c| c.link_loss = 2.0).contains("`link_loss` = 2.0: must be in [0, 1]"));
        assert!(shown(|c| c.crop = 20).contains("`crop` = 20: must be odd"));
    }

    #[test]
    fn bad_values_name_their_field() {
        assert_eq!(err(|c| c.grid_length = 0).field, "grid_length");
        assert_eq!(err(|c| c.grid_width = 0).field, "grid_width");
        assert_eq!(err(|c| c.sensing_range = 51.0).field, "sensing_range");
        assert_eq!(err(|c| c.sensing_range = f64::NAN).field, "sensing_range");
        assert_eq!(err(|c| c.sensing_range = 0.0).field, "sensing_range");
        let e = err(|c| {
            c.grid_length = 2;
            c.grid_width = 2;
            c.sensing_range = 1.0;
            c.uavs = 5
        });
        assert_eq!(e.field, "uavs");
        assert!(e.to_string().contains("1..=4"), "{e}");
        assert_eq!(err(|c| c.target_speed_max = 1.0).field, "target_speed_max");
        assert_eq!(err(|c| c.crop = 20).field, "crop");
        assert_eq!(err(|c| c.view_reach = 9).field, "view_reach");
        assert_eq!(
            err(|c| c.view_reach = MAX_VIEW_REACH + 1).field,
            "view_reach"
        );
        let e = err(|c| {
            c.crop = 1;
            c.view_reach = 3
        });
        assert_eq!(e.field, "view_reach");
        assert_eq!(err(|c| c.steps = 0).field, "steps");
        assert_eq!(err(|c| c.steps = 70_000).field, "steps");
        assert_eq!(err(|c| c.uav_decay = u32::MAX).field, "uav_decay");
        let huge = err(|c| {
            c.grid_length = 4096;
            c.grid_width = 4096;
            c.uavs = 1024;
        });
        assert!(
            huge.field.contains("uavs") && huge.field.contains("grid_length"),
            "{huge}"
        );
        assert!(huge.allowed.contains("GiB"), "{huge}");
        // The paper's largest sweep point fits easily.
        let big = MissionConfig {
            grid_length: 125,
            grid_width: 125,
            uavs: 20,
            ..MissionConfig::default()
        };
        assert!(
            big.memory_estimate() < 64 << 20,
            "{}",
            big.memory_estimate()
        );
        assert_eq!(err(|c| c.turn_probability = 1.5).field, "turn_probability");
        assert_eq!(err(|c| c.comm_range = -1.0).field, "comm_range");
        assert_eq!(err(|c| c.uav_decay = 0).field, "uav_decay");
        assert_eq!(
            err(|c| c.reward.local_tracking = f64::INFINITY).field,
            "reward.local_tracking"
        );
    }
}
