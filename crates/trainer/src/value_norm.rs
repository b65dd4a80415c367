//! Value normalisation (an extension, off by default; docs/model.md §8): the value net learns
//! the value targets standardised by running statistics of the targets, and its outputs are
//! mapped back to returns before the advantages are computed, as in MAPPO (Yu et al., 2022).
//! Missions across the sweeps' ranges differ in their returns' scale; standardised targets
//! keep the value net's regression at one scale while they change.

use serde::{Deserialize, Serialize};

/// Running mean and second moment of the value targets, exponentially weighted per update
/// and debiased by the weight accumulated so far.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ReturnStats {
    mean: f64,
    mean_sq: f64,
    weight: f64,
}

impl ReturnStats {
    /// Weight an update's statistics keep per later update.
    pub const DECAY: f64 = 0.99;
    /// The smallest variance the targets are divided by.
    pub const MIN_VARIANCE: f64 = 1e-4;

    /// The running mean and standard deviation; 0 and 1 before the first update.
    pub fn mean_sd(&self) -> (f32, f32) {
        if self.weight == 0.0 {
            return (0.0, 1.0);
        }
        let mean = self.mean / self.weight;
        let var = (self.mean_sq / self.weight - mean * mean).max(Self::MIN_VARIANCE);
        (mean as f32, var.sqrt() as f32)
    }

    /// Folds one update's value targets in.
    pub fn update(&mut self, targets: &[f32]) {
        if targets.is_empty() {
            return;
        }
        let n = targets.len() as f64;
        let mean = targets.iter().map(|&r| f64::from(r)).sum::<f64>() / n;
        let mean_sq = targets.iter().map(|&r| f64::from(r).powi(2)).sum::<f64>() / n;
        let d = Self::DECAY;
        self.mean = d * self.mean + (1.0 - d) * mean;
        self.mean_sq = d * self.mean_sq + (1.0 - d) * mean_sq;
        self.weight = d * self.weight + (1.0 - d);
    }

    /// Maps the value net's outputs back to returns.
    pub fn denormalise(&self, values: &mut [f32]) {
        let (mean, sd) = self.mean_sd();
        for v in values {
            *v = *v * sd + mean;
        }
    }

    /// Standardises returns into the value net's targets.
    pub fn normalise(&self, returns: &mut [f32]) {
        let (mean, sd) = self.mean_sd();
        for r in returns {
            *r = (*r - mean) / sd;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_update_gives_the_batch_statistics() {
        let mut s = ReturnStats::default();
        assert_eq!(s.mean_sd(), (0.0, 1.0));
        s.update(&[1.0, 3.0, 5.0, 7.0]);
        let (mean, sd) = s.mean_sd();
        assert!((mean - 4.0).abs() < 1e-5, "{mean}");
        assert!((sd - 5.0f32.sqrt()).abs() < 1e-5, "{sd}");
    }

    #[test]
    fn normalising_then_denormalising_gives_the_returns_back() {
        let mut s = ReturnStats::default();
        s.update(&[10.0, 20.0, 30.0]);
        s.update(&[-5.0, 50.0]);
        let returns = [12.5f32, -3.0, 40.0];
        let mut r = returns;
        s.normalise(&mut r);
        assert!(r.iter().zip(&returns).all(|(a, b)| a != b));
        s.denormalise(&mut r);
        for (a, b) in r.iter().zip(&returns) {
            assert!((a - b).abs() < 1e-4, "{a} against {b}");
        }
    }

    #[test]
    fn later_updates_move_the_mean_towards_them() {
        let mut s = ReturnStats::default();
        s.update(&[0.0; 8]);
        for _ in 0..500 {
            s.update(&[10.0; 8]);
        }
        let (mean, sd) = s.mean_sd();
        assert!(mean > 9.9, "{mean}");
        assert!(sd < 1.0, "{sd}");
    }

    #[test]
    fn constant_targets_are_divided_by_the_variance_floor_not_zero() {
        let mut s = ReturnStats::default();
        s.update(&[2.0; 4]);
        let (_, sd) = s.mean_sd();
        assert_eq!(sd, (ReturnStats::MIN_VARIANCE.sqrt()) as f32);
        let mut r = [2.0f32, 2.5];
        s.normalise(&mut r);
        assert!(r.iter().all(|x| x.is_finite()));
    }
}
