//! `argus eval`: one policy over seeded episodes (docs/model.md §7).

use anyhow::Result;
use argus_args::ScenarioArgs;
use argus_args::{Exec, PolicyArg};
use argus_core::{evaluate_with, Estimate, MetricsSummary, RewardTerms};
use clap::Args;

/// Options of `argus eval`.
#[derive(Args, Debug)]
pub struct EvalArgs {
    /// Policy: random, random-waypoint, a-cmommt, p-cmommt, pamts, or onnx:PATH (an exported
    /// policy network, run by ONNX Runtime).
    #[arg(long, value_name = "NAME")]
    pub policy: PolicyArg,
    /// How an onnx: policy picks actions from its probabilities.
    #[arg(long, value_enum, default_value_t = Exec::Sample)]
    pub exec: Exec,
    /// Number of episodes (episode i uses seed + i).
    #[arg(long, default_value_t = 50, value_parser = clap::value_parser!(u32).range(1..))]
    pub episodes: u32,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Also report what the reward paid (docs/model.md §6): per UAV and episode, each term
    /// summed over the steps (unweighted) and the weighted return, mean and standard error.
    #[arg(long)]
    pub rewards: bool,
    #[command(flatten)]
    pub scenario: ScenarioArgs,
}

/// Runs the evaluation and prints the result.
pub fn run(args: &EvalArgs) -> Result<()> {
    let config = args.scenario.load()?;
    let episodes = args.episodes as usize;
    let policy = args.policy.load(args.exec)?;
    policy.check(&config)?;
    let runs = evaluate_with(&config, &policy, episodes, |e| (e.metrics, e.returns))?;
    let summary = MetricsSummary::of(&runs.iter().map(|r| r.0).collect::<Vec<_>>());
    let returns = args
        .rewards
        .then(|| return_estimates(&runs, &config.reward));
    let exec = policy.is_onnx().then_some(args.exec.name());
    if args.json {
        let mut out = serde_json::json!({
            "policy": args.policy.name(),
            "exec": exec,
            "episodes": episodes,
            "seed": config.seed,
            "config": config,
            "eta": summary.eta,
            "sigma": summary.sigma,
            "beta": summary.beta,
        });
        if let Some(rows) = &returns {
            out["returns"] = rows
                .iter()
                .map(|(name, e)| (name.to_string(), serde_json::json!(e)))
                .collect::<serde_json::Map<_, _>>()
                .into();
        }
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        println!(
            "policy {}{}, {} episodes (seeds {}..={})",
            args.policy,
            exec.map(|e| format!(" ({e})")).unwrap_or_default(),
            episodes,
            config.seed,
            config.seed.wrapping_add(episodes as u64 - 1)
        );
        println!("{:<8} {:>10} {:>10}", "metric", "mean", "se");
        let rows: [(&str, Estimate); 3] = [
            ("eta", summary.eta),
            ("sigma", summary.sigma),
            ("beta", summary.beta),
        ];
        for (name, e) in rows {
            println!("{name:<8} {:>10.4} {:>10.4}", e.mean, e.se);
        }
        if let Some(rows) = &returns {
            println!("per UAV and episode (each term unweighted; return weighted):");
            for (name, e) in rows {
                println!("{name:<8} {:>10.3} {:>10.3}", e.mean, e.se);
            }
        }
    }
    Ok(())
}

/// Each reward term's per-UAV episode sum and the weighted return, over the episodes.
fn return_estimates(
    runs: &[(argus_core::EpisodeMetrics, RewardTerms)],
    weights: &argus_core::RewardWeights,
) -> Vec<(&'static str, Estimate)> {
    let mut rows: Vec<(&'static str, Estimate)> = RewardTerms::default()
        .named()
        .iter()
        .enumerate()
        .map(|(k, (name, _))| (*name, Estimate::of(runs.iter().map(|r| r.1.named()[k].1))))
        .collect();
    rows.push((
        "return",
        Estimate::of(runs.iter().map(|r| r.1.total(weights))),
    ));
    rows
}
