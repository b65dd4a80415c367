//! Validation while `argus train` runs: the policy, run greedily, at every point of the paper's
//! sweeps (Figs. 7-10) on validation seeds that neither training (1,000,000..) nor the
//! evaluation tables (0..49) use, against PAMTS and A-CMOMMT on the same seeds.

use crate::compare::{BestBaseline, Margins};
use anyhow::Result;
use argus_core::sweep::{figure, Figure};
use argus_core::{evaluate, ActionSelection, MetricsSummary, MissionConfig, PolicyFactory};
use argus_nn::Net;
use argus_plots::{self as plot, Point, Series};
use argus_policies::PolicySpec;
use argus_trainer::NetPolicyFactory;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::Arc;

/// First validation seed (the selection rule of `models/policy.json` uses the same).
pub const VALIDATION_SEED: u64 = 600_000;

/// The swept families validated: the paper's Figs. 7-10.
pub const FAMILIES: [&str; 4] = ["7", "8", "9", "10"];

/// One validation figure: a policy at a sweep point.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct ValidationRow {
    /// Training episodes when it was measured (0 for the baselines).
    pub episodes: u64,
    /// Sweep key (7..10).
    pub figure: String,
    /// Value of the swept parameter.
    pub value: u32,
    /// `policy` (the net being trained, greedy), `pamts` or `a-cmommt`.
    pub policy: String,
    /// Mean eta over the validation episodes.
    pub eta: f64,
    /// Mean sigma.
    pub sigma: f64,
    /// Mean beta.
    pub beta: f64,
}

/// The sweep points, each with its mission on the validation seeds.
pub struct Validation {
    points: Vec<(&'static Figure, u32, MissionConfig)>,
    episodes: usize,
    /// The best of PAMTS and A-CMOMMT at each point, in `points` order.
    best: Vec<BestBaseline>,
    /// The baselines' rows, measured once.
    pub baseline_rows: Vec<ValidationRow>,
}

fn row(episodes: u64, f: &Figure, value: u32, policy: &str, s: &MetricsSummary) -> ValidationRow {
    ValidationRow {
        episodes,
        figure: f.key.to_owned(),
        value,
        policy: policy.to_owned(),
        eta: s.eta.mean,
        sigma: s.sigma.mean,
        beta: s.beta.mean,
    }
}

impl Validation {
    /// Measures the baselines at every point of the families on `base`, `episodes` seeds each
    /// from `first_seed` on ([`VALIDATION_SEED`] for `argus train`).
    pub fn new(base: &MissionConfig, episodes: usize, first_seed: u64) -> Result<Self> {
        let mut points = Vec::new();
        for key in FAMILIES {
            let f = figure(key).expect("the paper's sweeps exist");
            for &v in f.values {
                let mut c = f.configure(base, v);
                c.seed = first_seed;
                points.push((f, v, c));
            }
        }
        let mut baseline_rows = Vec::new();
        let mut best = Vec::new();
        for (f, v, c) in &points {
            let (mut eta, mut sigma, mut beta) =
                (f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
            for spec in [PolicySpec::Pamts, PolicySpec::ACmommt] {
                let s = MetricsSummary::of(&evaluate(c, &spec, episodes)?);
                eta = eta.max(s.eta.mean);
                sigma = sigma.min(s.sigma.mean);
                beta = beta.max(s.beta.mean);
                baseline_rows.push(row(0, f, *v, spec.name(), &s));
            }
            best.push(BestBaseline { eta, sigma, beta });
        }
        Ok(Self {
            points,
            episodes,
            best,
            baseline_rows,
        })
    }

    /// The net run greedily at every point; also returns the score, the mean over points of
    /// its eta minus the best baseline's.
    pub fn measure(&self, net: &Net, episodes_done: u64) -> Result<(Vec<ValidationRow>, f64)> {
        let factory: &dyn PolicyFactory = &NetPolicyFactory {
            net: Arc::new(net.clone()),
            selection: ActionSelection::Greedy,
        };
        let mut rows = Vec::new();
        let mut margin = 0.0;
        for ((f, v, c), best) in self.points.iter().zip(&self.best) {
            let s = MetricsSummary::of(&evaluate(c, factory, self.episodes)?);
            margin += s.eta.mean - best.eta;
            rows.push(row(episodes_done, f, *v, "policy", &s));
        }
        Ok((rows, margin / self.points.len() as f64))
    }

    /// How many of `rows` (one measure) have an eta at least the better baseline's.
    pub fn points_ahead(&self, rows: &[ValidationRow]) -> usize {
        self.margins(rows).filter(Margins::eta_met).count()
    }

    /// How many of `rows` (one measure) meet all three targets: eta at least the better
    /// baseline's, sigma below both baselines', beta above both.
    pub fn points_all_three(&self, rows: &[ValidationRow]) -> usize {
        self.margins(rows).filter(Margins::all_met).count()
    }

    /// The margins of `rows` (one measure, in `points` order) over the best baselines.
    fn margins<'a>(&'a self, rows: &'a [ValidationRow]) -> impl Iterator<Item = Margins> + 'a {
        rows.iter()
            .zip(&self.best)
            .map(|(r, best)| Margins::of(r.eta, r.sigma, r.beta, best))
    }

    /// Plots, per family, the mean over its points of the policy's eta minus the best
    /// baseline's, against training episodes.
    pub fn plot(&self, path: &Path, rows: &[ValidationRow]) -> Result<()> {
        let series: Vec<Series> = FAMILIES
            .iter()
            .map(|&key| {
                let f = figure(key).expect("the paper's sweeps exist");
                let mut episodes: Vec<u64> = rows
                    .iter()
                    .filter(|r| r.policy == "policy" && r.figure == key)
                    .map(|r| r.episodes)
                    .collect();
                episodes.dedup();
                let points = episodes
                    .iter()
                    .map(|&e| {
                        let margins: Vec<f64> = rows
                            .iter()
                            .filter(|r| r.policy == "policy" && r.figure == key && r.episodes == e)
                            .map(|r| {
                                let i = self
                                    .points
                                    .iter()
                                    .position(|(pf, pv, _)| pf.key == key && *pv == r.value)
                                    .expect("rows come from these points");
                                r.eta - self.best[i].eta
                            })
                            .collect();
                        let n = margins.len() as f64;
                        let mean = margins.iter().sum::<f64>() / n;
                        let var = margins.iter().map(|m| (m - mean).powi(2)).sum::<f64>() / n;
                        Point {
                            x: e as f64,
                            mean,
                            se: (var / n).sqrt(),
                        }
                    })
                    .collect();
                Series {
                    name: format!("{} ({})", f.title, f.parameter),
                    points,
                }
            })
            .collect();
        plot::line_chart(
            path,
            &format!(
                "Validation, {} seeds per point: eta - best of PAMTS, A-CMOMMT",
                self.episodes
            ),
            "training episodes",
            "mean eta margin over the family's points",
            &series,
        )
    }
}
