//! Mission metrics (docs/model.md §7, eqs. 2-5) and their aggregation over episodes.

use serde::{Deserialize, Serialize};

/// The three figures of one episode.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeMetrics {
    /// eta_bar: mean over all N targets of the fraction of steps 1..=T each was observed.
    pub eta: f64,
    /// sigma_eta: population standard deviation of the per-target rates.
    pub sigma: f64,
    /// beta: sum of the global t_stamp over cells / (T C_L C_W).
    pub beta: f64,
}

impl EpisodeMetrics {
    /// From the per-target observed-step counts, the mission length T, the sum of the global
    /// t_stamp and the number of cells. Without targets, eta and sigma are 0.
    pub fn from_counts(observed_steps: &[u32], steps: u32, stamp_sum: u64, cells: usize) -> Self {
        let t = f64::from(steps);
        let n = observed_steps.len() as f64;
        let (eta, sigma) = if observed_steps.is_empty() {
            (0.0, 0.0)
        } else {
            let rates = observed_steps.iter().map(|&s| f64::from(s) / t);
            let eta = rates.clone().sum::<f64>() / n;
            let var = rates.map(|r| (r - eta) * (r - eta)).sum::<f64>() / n;
            (eta, var.sqrt())
        };
        Self {
            eta,
            sigma,
            beta: stamp_sum as f64 / (t * cells as f64),
        }
    }
}

/// Mean and standard error of one figure over episodes.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    /// Sample mean.
    pub mean: f64,
    /// Standard error of the mean (sample std / sqrt(n)); 0 for a single episode.
    pub se: f64,
}

impl Estimate {
    /// The estimate of a sample.
    pub fn of(values: impl IntoIterator<Item = f64>) -> Self {
        let v: Vec<f64> = values.into_iter().collect();
        let n = v.len() as f64;
        if v.is_empty() {
            return Self {
                mean: f64::NAN,
                se: f64::NAN,
            };
        }
        let mean = v.iter().sum::<f64>() / n;
        let se = if v.len() < 2 {
            0.0
        } else {
            let var = v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0);
            (var / n).sqrt()
        };
        Self { mean, se }
    }
}

/// The three figures over a set of episodes.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MetricsSummary {
    /// Episodes aggregated.
    pub episodes: usize,
    /// eta_bar.
    pub eta: Estimate,
    /// sigma_eta.
    pub sigma: Estimate,
    /// beta.
    pub beta: Estimate,
}

impl std::fmt::Display for MetricsSummary {
    /// `eta M +- SE, sigma M +- SE, beta M +- SE`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "eta {:.4} +- {:.4}, sigma {:.4} +- {:.4}, beta {:.4} +- {:.4}",
            self.eta.mean,
            self.eta.se,
            self.sigma.mean,
            self.sigma.se,
            self.beta.mean,
            self.beta.se
        )
    }
}

impl MetricsSummary {
    /// Aggregates episodes.
    pub fn of(episodes: &[EpisodeMetrics]) -> Self {
        Self {
            episodes: episodes.len(),
            eta: Estimate::of(episodes.iter().map(|e| e.eta)),
            sigma: Estimate::of(episodes.iter().map(|e| e.sigma)),
            beta: Estimate::of(episodes.iter().map(|e| e.beta)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_episode() {
        // T = 4, three targets seen 4, 2 and 0 times; 2 cells with stamps summing to 6.
        let m = EpisodeMetrics::from_counts(&[4, 2, 0], 4, 6, 2);
        assert!((m.eta - 0.5).abs() < 1e-12);
        // rates 1, 0.5, 0: deviations 0.5, 0, -0.5 -> var = 0.5/3.
        assert!((m.sigma - (0.5f64 / 3.0).sqrt()).abs() < 1e-12);
        assert!((m.beta - 6.0 / 8.0).abs() < 1e-12);
    }

    #[test]
    fn no_targets_gives_zero_rates() {
        let m = EpisodeMetrics::from_counts(&[], 10, 0, 4);
        assert_eq!((m.eta, m.sigma, m.beta), (0.0, 0.0, 0.0));
    }

    #[test]
    fn estimate_uses_the_sample_standard_error() {
        let e = Estimate::of([1.0, 2.0, 3.0, 4.0]);
        assert!((e.mean - 2.5).abs() < 1e-12);
        // sample var = 5/3, se = sqrt(5/3 / 4)
        assert!((e.se - (5.0f64 / 12.0).sqrt()).abs() < 1e-12);
        assert_eq!(Estimate::of([7.0]).se, 0.0);
    }
}
