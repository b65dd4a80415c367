//! The per-UAV reward of eqs. 28-35 (docs/model.md §6). Pure functions of the terms' inputs,
//! so that each term can be checked by hand; [`crate::sim::Mission`] gathers the inputs.

use crate::config::RewardWeights;

/// The seven terms of one UAV's reward at one step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RewardTerms {
    /// l_r1.
    pub local_tracking: f64,
    /// g_r1.
    pub global_tracking: f64,
    /// h_r1.
    pub history_tracking: f64,
    /// l_r2.
    pub local_exploration: f64,
    /// g_r2.
    pub global_exploration: f64,
    /// r3 (<= 0).
    pub proximity: f64,
    /// r4 (-5 or 0).
    pub boundary: f64,
}

impl RewardTerms {
    /// The terms by their paper names, in the order of the fields.
    pub fn named(&self) -> [(&'static str, f64); 7] {
        [
            ("l_r1", self.local_tracking),
            ("g_r1", self.global_tracking),
            ("h_r1", self.history_tracking),
            ("l_r2", self.local_exploration),
            ("g_r2", self.global_exploration),
            ("r3", self.proximity),
            ("r4", self.boundary),
        ]
    }

    /// Adds `k` times `other`, term by term.
    pub fn add_scaled(&mut self, other: &RewardTerms, k: f64) {
        self.local_tracking += k * other.local_tracking;
        self.global_tracking += k * other.global_tracking;
        self.history_tracking += k * other.history_tracking;
        self.local_exploration += k * other.local_exploration;
        self.global_exploration += k * other.global_exploration;
        self.proximity += k * other.proximity;
        self.boundary += k * other.boundary;
    }

    /// r = sum of the weighted tracking and exploration terms, plus r3 (weight 1 in the
    /// paper) and r4 (eqs. 28-35).
    pub fn total(&self, w: &RewardWeights) -> f64 {
        w.local_tracking * self.local_tracking
            + w.global_tracking * self.global_tracking
            + w.history_tracking * self.history_tracking
            + w.local_exploration * self.local_exploration
            + w.global_exploration * self.global_exploration
            + w.proximity * self.proximity
            + self.boundary
    }
}

/// l_r1 for pairs `(d, w)`, one per target: `min(sum over targets with d < d_s of
/// d_s / (20 d w), 1)`, d = 0 counted as 1, each target's term divided by the number w of UAVs
/// it is credited to (this one included; a `w` of 0 counts as 1). `w = 1` for every target is
/// the paper's l_r1 (docs/model.md §6, `reward.tracking_credit`).
pub fn local_tracking(sensing_range: f64, targets: impl IntoIterator<Item = (f64, u32)>) -> f64 {
    targets
        .into_iter()
        .filter(|&(d, _)| d < sensing_range)
        .map(|(d, w)| {
            let d = if d == 0.0 { 1.0 } else { d };
            sensing_range / (20.0 * d * f64::from(w.max(1)))
        })
        .sum::<f64>()
        .min(1.0)
}

/// l_r2 and g_r2: min(C_L C_W (beta_t - beta_{t-1}) / (M d_s), 1), no lower clip.
pub fn exploration(cells: usize, uavs: u32, sensing_range: f64, beta: f64, beta_prev: f64) -> f64 {
    (cells as f64 * (beta - beta_prev) / (f64::from(uavs) * sensing_range)).min(1.0)
}

/// beta_t = stamp_sum / (t * cells); 0 at t = 0.
pub fn exploration_rate(stamp_sum: u64, t: u32, cells: usize) -> f64 {
    if t == 0 {
        0.0
    } else {
        stamp_sum as f64 / (f64::from(t) * cells as f64)
    }
}

/// r3: sum over the other UAVs of -0.2 if 0.8 d_s <= d < d_s, -0.5 if 0.5 d_s <= d < 0.8 d_s,
/// -1 if d < 0.5 d_s.
pub fn proximity(sensing_range: f64, uav_distances: impl IntoIterator<Item = f64>) -> f64 {
    uav_distances
        .into_iter()
        .map(|d| {
            if d < 0.5 * sensing_range {
                -1.0
            } else if d < 0.8 * sensing_range {
                -0.5
            } else if d < sensing_range {
                -0.2
            } else {
                0.0
            }
        })
        .sum()
}

/// r4: -5 when the chosen move would have left the grid.
pub fn boundary(rejected: bool) -> f64 {
    if rejected {
        -5.0
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn local_tracking_by_hand() {
        // The paper's (one UAV credited per target), d_s = 5: targets at 0 (counts as 1 ->
        // 0.25), 2 (0.125), 5 (not < d_s).
        let paper = |ds: &[f64]| ds.iter().map(|&d| (d, 1)).collect::<Vec<_>>();
        assert!((local_tracking(5.0, paper(&[0.0, 2.0, 5.0])) - 0.375).abs() < 1e-12);
        // Clipped at 1: five targets on the UAV's cell give 1.25.
        assert_eq!(local_tracking(5.0, paper(&[0.0; 5])), 1.0);
        assert_eq!(local_tracking(5.0, []), 0.0);
    }

    #[test]
    fn shared_local_tracking_by_hand() {
        // d_s = 5: a target at 2 watched by 2 UAVs (0.0625), one at 0 watched by this UAV
        // alone (0.25), one at 1 by 4 (0.0625), one at 5 (not < d_s).
        let r = local_tracking(5.0, [(2.0, 2), (0.0, 1), (1.0, 4), (5.0, 1)]);
        assert!((r - 0.375).abs() < 1e-12);
        // d = 0 counts as 1 before the division by w.
        assert_eq!(local_tracking(5.0, [(0.0, 2)]), 0.125);
    }

    #[test]
    fn exploration_by_hand() {
        // 2500 cells, M = 5, d_s = 5: beta gains 0.004 -> 2500 * 0.004 / 25 = 0.4.
        assert!((exploration(2500, 5, 5.0, 0.014, 0.010) - 0.4).abs() < 1e-12);
        assert_eq!(exploration(2500, 5, 5.0, 0.5, 0.0), 1.0);
        // No lower clip.
        assert!((exploration(2500, 5, 5.0, 0.0, 0.01) + 1.0).abs() < 1e-12);
        assert!((exploration_rate(30, 3, 10) - 1.0).abs() < 1e-12);
        assert_eq!(exploration_rate(30, 0, 10), 0.0);
    }

    #[test]
    fn proximity_by_hand() {
        // d_s = 5: 4.0 -> -0.2, 3.9 -> -0.5, 2.5 -> -0.5, 2.4 -> -1, 5 -> 0.
        assert!((proximity(5.0, [4.0, 3.9, 2.5, 2.4, 5.0]) + 2.2).abs() < 1e-12);
    }

    #[test]
    fn total_weights_each_term() {
        let t = RewardTerms {
            local_tracking: 1.0,
            global_tracking: 0.5,
            history_tracking: 1.0,
            local_exploration: 0.5,
            global_exploration: -1.0,
            proximity: -0.2,
            boundary: boundary(true),
        };
        let expect = 0.6 + 0.1 + 0.2 + 0.35 - 0.3 - 0.2 - 5.0;
        assert!((t.total(&RewardWeights::default()) - expect).abs() < 1e-12);
        assert_eq!(boundary(false), 0.0);
        // total is linear, so a sum of steps' terms gives the sum of their totals.
        let mut sum = RewardTerms::default();
        sum.add_scaled(&t, 2.0);
        sum.add_scaled(&t, 0.5);
        assert!((sum.total(&RewardWeights::default()) - 2.5 * expect).abs() < 1e-12);
        assert_eq!(sum.named()[3], ("l_r2", 1.25));
        let half = RewardWeights {
            proximity: 0.5,
            ..RewardWeights::default()
        };
        assert!((t.total(&half) - (expect + 0.1)).abs() < 1e-12);
    }
}
