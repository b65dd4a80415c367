//! The paper's evaluation sweeps (docs/model.md §9, Figs. 7-10) as pure data.
//!
//! Each [`Figure`] varies one parameter of an otherwise default [`MissionConfig`] over five
//! values; [`Figure::apply`] writes a value into a configuration. Running the episodes and
//! writing results is left to the callers (the `argus sweep` command).

use crate::MissionConfig;

/// One of the paper's sweeps: a parameter and the values it takes.
#[derive(Clone, Copy, Debug)]
pub struct Figure {
    /// How the command line names it: the paper's figure number (7..=10), or `loss`.
    pub key: &'static str,
    /// File stem of its outputs (`fig7`, ..., `loss`) and its title (`Fig. 7`, ...).
    pub stem: &'static str,
    /// Its title.
    pub title: &'static str,
    /// Name of the swept parameter, as a scenario key (`grid_side` sets both grid sides).
    pub parameter: &'static str,
    /// Human-readable axis label.
    pub label: &'static str,
    /// The values, in increasing order.
    pub values: &'static [u32],
    setter: fn(&mut MissionConfig, u32),
}

impl Figure {
    /// Writes `value` of the swept parameter into `config`.
    pub fn apply(&self, config: &mut MissionConfig, value: u32) {
        (self.setter)(config, value);
    }

    /// A copy of `base` with the swept parameter set to `value`.
    pub fn configure(&self, base: &MissionConfig, value: u32) -> MissionConfig {
        let mut c = base.clone();
        self.apply(&mut c, value);
        c
    }
}

/// Figs. 7-10 of the paper, in order, and the lossy radio's sweep (docs/model.md §3.7).
pub const FIGURES: [Figure; 5] = [
    Figure {
        key: "7",
        stem: "fig7",
        title: "Fig. 7",
        parameter: "uavs",
        label: "number of UAVs M",
        values: &[2, 5, 10, 15, 20],
        setter: |c, v| c.uavs = v,
    },
    Figure {
        key: "8",
        stem: "fig8",
        title: "Fig. 8",
        parameter: "steps",
        label: "mission length T (steps)",
        values: &[100, 200, 300, 400, 500],
        setter: |c, v| c.steps = v,
    },
    Figure {
        key: "9",
        stem: "fig9",
        title: "Fig. 9",
        parameter: "grid_side",
        label: "grid side C_L = C_W (cells)",
        values: &[25, 50, 75, 100, 125],
        setter: |c, v| {
            c.grid_length = v;
            c.grid_width = v;
        },
    },
    Figure {
        key: "10",
        stem: "fig10",
        title: "Fig. 10",
        parameter: "comm_range",
        label: "communication range d_c (cells)",
        values: &[0, 5, 10, 15, 20],
        setter: |c, v| c.comm_range = f64::from(v),
    },
    Figure {
        key: "loss",
        stem: "loss",
        title: "Lossy radio",
        parameter: "link_loss",
        label: "link loss at d_c (%)",
        values: &[0, 10, 20, 40, 60, 80],
        setter: |c, v| c.link_loss = f64::from(v) / 100.0,
    },
];

/// The sweep the command line names `key` (7, 8, 9, 10 or loss).
pub fn figure(key: &str) -> Option<&'static Figure> {
    FIGURES.iter().find(|f| f.key == key)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figures_set_their_parameter_and_nothing_else() {
        let base = MissionConfig::default();
        let c = figure("7").unwrap().configure(&base, 15);
        assert_eq!(
            c,
            MissionConfig {
                uavs: 15,
                ..base.clone()
            }
        );
        let c = figure("8").unwrap().configure(&base, 400);
        assert_eq!(
            c,
            MissionConfig {
                steps: 400,
                ..base.clone()
            }
        );
        let c = figure("9").unwrap().configure(&base, 75);
        assert_eq!(
            c,
            MissionConfig {
                grid_length: 75,
                grid_width: 75,
                ..base.clone()
            }
        );
        let c = figure("10").unwrap().configure(&base, 0);
        assert_eq!(
            c,
            MissionConfig {
                comm_range: 0.0,
                ..base.clone()
            }
        );
        assert!(figure("6").is_none());
        let c = figure("loss").unwrap().configure(&base, 40);
        assert_eq!(
            c,
            MissionConfig {
                link_loss: 0.4,
                ..base.clone()
            }
        );
    }

    #[test]
    fn every_point_is_valid_and_the_defaults_are_swept() {
        let base = MissionConfig::default();
        for f in &FIGURES {
            // The paper's five points; the lossy radio's six, 0-80%.
            assert_eq!(f.values.len(), if f.key == "loss" { 6 } else { 5 });
            assert!(f.values.windows(2).all(|w| w[0] < w[1]));
            for &v in f.values {
                f.configure(&base, v).validate().unwrap();
            }
            // Each sweep passes through the default setting.
            assert!(
                f.values.iter().any(|&v| f.configure(&base, v) == base),
                "{}",
                f.title
            );
        }
    }
}
