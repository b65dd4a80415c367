//! `argus sweep`: the paper's Figs. 7-10 (docs/model.md §9) as a CSV and one plot per metric.

use anyhow::{anyhow, bail, Context, Result};
use argus_args::ScenarioArgs;
use argus_args::{Exec, PolicyArg};
use argus_core::sweep::{figure, Figure};
use argus_core::{evaluate, MetricsSummary};
use argus_plots::{self as plot, Point, Series};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Options of `argus sweep`.
#[derive(Args, Debug)]
pub struct SweepArgs {
    /// The sweep: paper figure 7 (uavs), 8 (steps), 9 (grid side), 10 (comm_range), or
    /// `loss` (the lossy radio's link_loss, 0-80%).
    #[arg(long, value_parser = ["7", "8", "9", "10", "loss"])]
    pub figure: String,
    /// Comma-separated policies, baseline names or onnx:PATH
    /// [default: a-cmommt,p-cmommt,pamts,random,onnx:models/policy.onnx, the shipped policy].
    #[arg(long, value_delimiter = ',', value_name = "A,B,...")]
    pub policies: Vec<PolicyArg>,
    /// How onnx: policies pick actions from their probabilities (default: greedy, the shipped
    /// policy's decision rule, as in the README's tables; `sample` as in docs/model.md §5).
    #[arg(long, value_enum, default_value_t = Exec::Greedy)]
    pub exec: Exec,
    /// Episodes per (policy, value) point.
    #[arg(long, default_value_t = 50, value_parser = clap::value_parser!(u32).range(1..))]
    pub episodes: u32,
    /// Output directory [default: out/fig{N}, or out/loss].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Base scenario; the swept parameter is overwritten at each point.
    #[command(flatten)]
    pub scenario: ScenarioArgs,
}

/// One CSV row: a (policy, value) point.
#[derive(Serialize, Deserialize, Debug, Clone)]
pub struct Row {
    /// Sweep key.
    pub figure: String,
    /// Swept parameter.
    pub parameter: String,
    /// Its value at this point.
    pub value: u32,
    /// Policy name, as `--policies` names it.
    pub policy: String,
    /// Episodes measured.
    pub episodes: usize,
    /// Mean eta and its standard error.
    pub eta: f64,
    /// See `eta`.
    pub eta_se: f64,
    /// Mean sigma and its standard error.
    pub sigma: f64,
    /// See `sigma`.
    pub sigma_se: f64,
    /// Mean beta and its standard error.
    pub beta: f64,
    /// See `beta`.
    pub beta_se: f64,
}

/// Runs the sweep and writes `fig{N}.csv` and `fig{N}_{eta,sigma,beta}.png` under the out dir.
pub fn run(args: &SweepArgs) -> Result<()> {
    let fig = figure(&args.figure).ok_or_else(|| anyhow!("no sweep {}", args.figure))?;
    let swept = |key: &str| {
        key == fig.parameter
            || (fig.parameter == "grid_side" && matches!(key, "grid_length" | "grid_width"))
    };
    if let Some(s) = args
        .scenario
        .set
        .iter()
        .find(|s| swept(s.split('=').next().unwrap_or("").trim()))
    {
        bail!(
            "`--set {s}` conflicts with {}, which sweeps `{}`",
            fig.title,
            fig.parameter
        );
    }
    let base = args.scenario.load()?;
    let names: Vec<PolicyArg> = if args.policies.is_empty() {
        let mut all = PolicyArg::baselines();
        all.push(
            "onnx:models/policy.onnx"
                .parse()
                .map_err(anyhow::Error::msg)?,
        );
        all
    } else {
        args.policies.clone()
    };
    // Fail before spending time on episodes.
    plot::ensure_font()?;
    let policies = names
        .iter()
        .map(|p| p.load(args.exec))
        .collect::<Result<Vec<_>>>()?;
    for &v in fig.values {
        let config = fig.configure(&base, v);
        let at = || format!("{} at {} = {v}", fig.title, fig.parameter);
        config.validate().with_context(at)?;
        for p in &policies {
            p.check(&config).with_context(at)?;
        }
    }
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("out/{}", fig.stem)));
    std::fs::create_dir_all(&out)
        .with_context(|| format!("cannot create output directory {}", out.display()))?;

    let episodes = args.episodes as usize;
    let bar = ProgressBar::new((names.len() * fig.values.len()) as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:30} {pos}/{len} points, {elapsed} elapsed, ETA {eta}  {msg}",
        )
        .expect("valid template"),
    );
    let mut rows = Vec::new();
    for (name, policy) in names.iter().map(PolicyArg::name).zip(&policies) {
        for &value in fig.values {
            bar.set_message(format!("{name} {}={value}", fig.parameter));
            let config = fig.configure(&base, value);
            let s = MetricsSummary::of(&evaluate(&config, policy, episodes)?);
            rows.push(Row {
                figure: fig.key.to_owned(),
                parameter: fig.parameter.to_owned(),
                value,
                policy: name.clone(),
                episodes,
                eta: s.eta.mean,
                eta_se: s.eta.se,
                sigma: s.sigma.mean,
                sigma_se: s.sigma.se,
                beta: s.beta.mean,
                beta_se: s.beta.se,
            });
            bar.inc(1);
        }
    }
    bar.finish_and_clear();

    let csv_path = out.join(format!("{}.csv", fig.stem));
    write_csv(&csv_path, &rows)?;
    println!("wrote {}", csv_path.display());
    let names: Vec<String> = names.iter().map(PolicyArg::name).collect();
    let md_path = out.join(format!("{}.md", fig.stem));
    std::fs::write(&md_path, markdown(fig, &names, &rows))
        .with_context(|| format!("cannot write {}", md_path.display()))?;
    println!("wrote {}", md_path.display());
    for path in write_plots(fig, &names, &rows, &out)? {
        println!("wrote {}", path.display());
    }
    Ok(())
}

/// One Markdown table per metric: a row per policy, a column per swept value, `mean ± se`.
fn markdown(fig: &Figure, policies: &[String], rows: &[Row]) -> String {
    type Pick = fn(&Row) -> (f64, f64);
    let metrics: [(&str, Pick); 3] = [
        ("eta", |r| (r.eta, r.eta_se)),
        ("sigma", |r| (r.sigma, r.sigma_se)),
        ("beta", |r| (r.beta, r.beta_se)),
    ];
    let mut md = String::new();
    for (name, pick) in metrics {
        md += &format!("{name} | ");
        md += &fig
            .values
            .iter()
            .map(|v| format!("{} = {v}", fig.parameter))
            .collect::<Vec<_>>()
            .join(" | ");
        md += "\n";
        md += &vec!["---"; fig.values.len() + 1].join("|");
        md += "\n";
        for p in policies {
            md += p;
            for v in fig.values {
                let cell = rows
                    .iter()
                    .find(|r| &r.policy == p && r.value == *v)
                    .map(|r| {
                        let (m, se) = pick(r);
                        format!("{m:.3} ± {se:.3}")
                    })
                    .unwrap_or_default();
                md += &format!(" | {cell}");
            }
            md += "\n";
        }
        md += "\n";
    }
    md
}

/// Writes `rows` as a CSV file with a header.
pub fn write_csv<T: Serialize>(path: &Path, rows: &[T]) -> Result<()> {
    let mut w =
        csv::Writer::from_path(path).with_context(|| format!("cannot write {}", path.display()))?;
    for row in rows {
        w.serialize(row)?;
    }
    w.flush()?;
    Ok(())
}

/// One PNG per metric; returns the paths written.
fn write_plots(
    fig: &Figure,
    policies: &[String],
    rows: &[Row],
    out: &Path,
) -> Result<Vec<PathBuf>> {
    type Pick = fn(&Row) -> (f64, f64);
    let metrics: [(&str, &str, Pick); 3] = [
        ("eta", "eta (mean observation rate)", |r| (r.eta, r.eta_se)),
        ("sigma", "sigma (std. dev. of observation rate)", |r| {
            (r.sigma, r.sigma_se)
        }),
        ("beta", "beta (coverage)", |r| (r.beta, r.beta_se)),
    ];
    let mut written = Vec::new();
    for (name, y_label, pick) in metrics {
        let series: Vec<Series> = policies
            .iter()
            .map(|p| Series {
                name: p.clone(),
                points: rows
                    .iter()
                    .filter(|r| &r.policy == p)
                    .map(|r| {
                        let (mean, se) = pick(r);
                        Point {
                            x: f64::from(r.value),
                            mean,
                            se,
                        }
                    })
                    .collect(),
            })
            .collect();
        let path = out.join(format!("{}_{name}.png", fig.stem));
        let title = format!("{}: {name} vs {}", fig.title, fig.parameter);
        plot::line_chart(&path, &title, fig.label, y_label, &series)?;
        written.push(path);
    }
    Ok(written)
}
