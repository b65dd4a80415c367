//! A rollout's observations: compact samples where the missions' crop has a compact form
//! (docs/model.md §4.1), which the nets' first layer turns into floats, and float crops
//! otherwise (a foveal crop, `view_reach` beyond the crop's half side).

use argus_core::compact::{compact_len, expand, has_compact_form};
use argus_core::maps::ObsParams;
use argus_core::{Action, VecMission};
use argus_nn::{Inputs, IN_LEN};

/// Observations of one rollout, sample after sample (step-major, then episode slot and UAV).
#[derive(Debug)]
pub(crate) enum Observations {
    /// `IN_LEN` floats per sample.
    Dense(Vec<f32>),
    /// `len` values per sample ([`compact_len`]).
    Compact { samples: Vec<u16>, len: usize },
}

impl Default for Observations {
    fn default() -> Self {
        Self::Dense(Vec::new())
    }
}

impl Observations {
    /// Room for `samples` observations of `sim`'s missions, in the form their crop allows.
    pub(crate) fn start(&mut self, sim: &VecMission, samples: usize) {
        let cfg = sim.config();
        if has_compact_form(ObsParams::of(cfg)) {
            let len = compact_len(cfg.crop);
            let mut buf = match std::mem::take(self) {
                Self::Compact { samples, .. } => samples,
                Self::Dense(_) => Vec::new(),
            };
            buf.resize(samples * len, 0);
            *self = Self::Compact { samples: buf, len };
        } else {
            let mut buf = match std::mem::take(self) {
                Self::Dense(v) => v,
                Self::Compact { .. } => Vec::new(),
            };
            buf.resize(samples * IN_LEN, 0.0);
            *self = Self::Dense(buf);
        }
    }

    /// Where the samples `first..` of `sim`'s agents lie in the buffer.
    fn span(&self, sim: &VecMission, first: usize) -> std::ops::Range<usize> {
        let len = match self {
            Self::Dense(_) => IN_LEN,
            Self::Compact { len, .. } => *len,
        };
        first * len..(first + sim.agents()) * len
    }

    /// Writes the current observations of `sim` as samples `first..`.
    pub(crate) fn observe(&mut self, sim: &VecMission, first: usize) {
        let at = self.span(sim, first);
        match self {
            Self::Dense(v) => sim.observe(&mut v[at]),
            Self::Compact { samples, .. } => sim.observe_compact(&mut samples[at]),
        }
    }

    /// Steps `sim` with `actions` (its rewards into `rewards`) and writes the observations
    /// after the step as samples `first..` (each mission's crops right after its step).
    pub(crate) fn step(
        &mut self,
        sim: &mut VecMission,
        actions: &[Action],
        rewards: &mut [f32],
        first: usize,
    ) {
        let at = self.span(sim, first);
        match self {
            Self::Dense(v) => sim.step_observe(actions, rewards, &mut v[at]),
            Self::Compact { samples, .. } => {
                sim.step_observe_compact(actions, rewards, &mut samples[at])
            }
        }
    }

    /// Every sample, as the nets read them.
    pub(crate) fn inputs(&self) -> Inputs<'_> {
        match self {
            Self::Dense(v) => Inputs::Dense(v),
            Self::Compact { samples, len } => Inputs::Compact {
                samples,
                len: *len,
                expand,
            },
        }
    }
}
