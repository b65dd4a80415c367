//! `argus compare`: the learned policy against the strongest baselines at every point of the
//! paper's sweeps, from the CSVs `argus sweep` wrote: at each point, is its eta at least the best
//! of theirs, its sigma below all of theirs and its beta above all of theirs; where not, by
//! how much.

use crate::sweep::Row;
use anyhow::{bail, Context, Result};
use argus_core::sweep::figure;
use clap::Args;
use std::fmt::Write as _;
use std::path::PathBuf;

/// Options of `argus compare`.
#[derive(Args, Debug)]
pub struct CompareArgs {
    /// Folder holding `figN/figN.csv` of each sweep.
    #[arg(long, default_value = "results")]
    pub results: PathBuf,
    /// Sweeps to read.
    #[arg(long, value_delimiter = ',', default_value = "7,8,9,10")]
    pub figures: Vec<String>,
    /// The policy compared, as named in the CSVs.
    #[arg(long, default_value = "onnx:models/policy.onnx")]
    pub policy: String,
    /// The baselines it is compared against.
    #[arg(long, value_delimiter = ',', default_value = "pamts,a-cmommt")]
    pub against: Vec<String>,
    /// Markdown table written [default: RESULTS/compare.md].
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// The best of the baselines at one sweep point: the highest eta, the lowest sigma and the
/// highest beta among them.
#[derive(Clone, Copy, Debug)]
pub struct BestBaseline {
    /// Highest eta.
    pub eta: f64,
    /// Lowest sigma.
    pub sigma: f64,
    /// Highest beta.
    pub beta: f64,
}

/// A policy's margins over the best baselines at one point (issue 14's targets): eta is met
/// when at least theirs, sigma when below all of theirs, beta when above all of theirs.
#[derive(Clone, Copy, Debug)]
pub struct Margins {
    /// Its eta minus the highest.
    pub eta: f64,
    /// The lowest sigma minus its own.
    pub sigma: f64,
    /// Its beta minus the highest.
    pub beta: f64,
}

impl Margins {
    /// The margins of a policy with these figures over `best`.
    pub fn of(eta: f64, sigma: f64, beta: f64, best: &BestBaseline) -> Self {
        Self {
            eta: eta - best.eta,
            sigma: best.sigma - sigma,
            beta: beta - best.beta,
        }
    }

    /// Whether the eta target is met.
    pub fn eta_met(&self) -> bool {
        self.eta >= 0.0
    }

    /// Whether all three targets are met.
    pub fn all_met(&self) -> bool {
        self.eta_met() && self.sigma > 0.0 && self.beta > 0.0
    }
}

/// A signed gap as text: `+0.012` when met, else `-0.034`.
fn gap(x: f64) -> String {
    format!("{x:+.3}")
}

/// Runs `argus compare`.
pub fn run(args: &CompareArgs) -> Result<()> {
    let mut md = format!(
        "{} against the best of {} at each sweep point (means ± standard errors over the \
         episodes of the CSVs). eta: its eta minus the best baseline's (met when >= 0); sigma: \
         the lowest baseline sigma minus its own (met when > 0); beta: its beta minus the \
         highest baseline beta (met when > 0).\n\n",
        args.policy,
        args.against.join(", ")
    );
    md += "sweep | point | eta | best baseline eta | eta margin | sigma | sigma margin | beta | beta margin | all three\n";
    md += "---|---|---|---|---|---|---|---|---|---\n";
    let (mut points, mut met_eta, mut met_all) = (0, 0, 0);
    for key in &args.figures {
        let fig = figure(key).with_context(|| format!("--figures: no sweep `{key}`"))?;
        let path = args
            .results
            .join(fig.stem)
            .join(format!("{}.csv", fig.stem));
        let mut reader = csv::Reader::from_path(&path)
            .with_context(|| format!("cannot read {} (run argus sweep first)", path.display()))?;
        let rows: Vec<Row> = reader
            .deserialize()
            .collect::<Result<_, _>>()
            .with_context(|| format!("reading {}", path.display()))?;
        for &value in fig.values {
            let at = |policy: &str| rows.iter().find(|r| r.policy == policy && r.value == value);
            let Some(ours) = at(&args.policy) else {
                bail!(
                    "{}: no row of {} at {} = {value}",
                    path.display(),
                    args.policy,
                    fig.parameter
                );
            };
            let theirs = args
                .against
                .iter()
                .map(|b| {
                    at(b).with_context(|| {
                        format!(
                            "{}: no row of {b} at {} = {value}",
                            path.display(),
                            fig.parameter
                        )
                    })
                })
                .collect::<Result<Vec<_>>>()?;
            let best = |f: fn(&Row) -> f64, pick: fn(f64, f64) -> f64| {
                theirs
                    .iter()
                    .map(|r| f(r))
                    .reduce(pick)
                    .expect("at least one baseline")
            };
            let best_eta = best(|r| r.eta, f64::max);
            let margins = Margins::of(
                ours.eta,
                ours.sigma,
                ours.beta,
                &BestBaseline {
                    eta: best_eta,
                    sigma: best(|r| r.sigma, f64::min),
                    beta: best(|r| r.beta, f64::max),
                },
            );
            let (eta_margin, sigma_margin, beta_margin) =
                (margins.eta, margins.sigma, margins.beta);
            let all = margins.all_met();
            points += 1;
            met_eta += usize::from(margins.eta_met());
            met_all += usize::from(all);
            writeln!(
                md,
                "{} | {} = {value} | {:.3} ± {:.3} | {best_eta:.3} | {} | {:.3} ± {:.3} | {} | {:.3} ± {:.3} | {} | {}",
                fig.title,
                fig.parameter,
                ours.eta,
                ours.eta_se,
                gap(eta_margin),
                ours.sigma,
                ours.sigma_se,
                gap(sigma_margin),
                ours.beta,
                ours.beta_se,
                gap(beta_margin),
                if all { "met" } else { "missed" }
            )?;
        }
    }
    let summary = format!(
        "eta at least the best baseline's at {met_eta} of {points} points; all three targets at \
         {met_all} of {points}."
    );
    md += &format!("\n{summary}\n");
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| args.results.join("compare.md"));
    std::fs::write(&out, &md).with_context(|| format!("cannot write {}", out.display()))?;
    println!("{summary}\nwrote {}", out.display());
    Ok(())
}
