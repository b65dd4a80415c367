//! `argus export`: a training checkpoint's policy as ONNX, evaluated through ONNX Runtime, with
//! a metadata file beside it.

use anyhow::{Context, Result};
use argus_args::{Exec, PolicyArg};
use argus_core::{evaluate, MetricsSummary, MissionConfig};
use argus_trainer::Trainer;
use clap::Args;
use std::path::PathBuf;

/// Options of `argus export`.
#[derive(Args, Debug)]
pub struct ExportArgs {
    /// Training run folder (holds checkpoint.safetensors, log.csv and run.json).
    #[arg(long, default_value = "runs/train")]
    pub run: PathBuf,
    /// Checkpoint to export [default: RUN/checkpoint.safetensors, the latest].
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
    /// Where to write the model [default: RUN/policy.onnx]; the metadata goes next to it as
    /// `<stem>.json`. Shipping a model means naming `models/policy.onnx` here.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Overwrite the model and its metadata if they exist, instead of refusing.
    #[arg(long)]
    pub force: bool,
    /// Episodes of the evaluation at the training scenario (seeds 0..).
    #[arg(long, default_value_t = 50)]
    pub eval_episodes: usize,
}

/// Training wall time up to `episodes` from log.csv: `wall_s` restarts at 0 in every resumed
/// process.
fn training_wall_s(log: &std::path::Path, episodes: u64) -> Result<f64> {
    let mut r =
        csv::Reader::from_path(log).with_context(|| format!("reading {}", log.display()))?;
    let mut total = 0.0;
    let mut last = 0.0;
    for row in r.deserialize::<crate::train::LogRow>() {
        let row = row?;
        if row.episodes > episodes {
            break;
        }
        if row.wall_s < last {
            total += last;
        }
        last = row.wall_s;
    }
    Ok(total + last)
}

/// Runs `argus export`.
pub fn run(args: &ExportArgs) -> Result<()> {
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| args.run.join("policy.onnx"));
    let meta_path = out.with_extension("json");
    for path in [&out, &meta_path] {
        if path.exists() && !args.force {
            anyhow::bail!(
                "{} exists: --force overwrites it, or name another --out",
                path.display()
            );
        }
    }
    let checkpoint = args
        .checkpoint
        .clone()
        .unwrap_or_else(|| args.run.join("checkpoint.safetensors"));
    let trainer = Trainer::resume(&checkpoint, None)?;
    let run_info: serde_json::Value = std::fs::read_to_string(args.run.join("run.json"))
        .ok()
        .and_then(|s| serde_json::from_str(&s).ok())
        .unwrap_or(serde_json::Value::Null);
    let commit = run_info["commit"].as_str().unwrap_or("unknown").to_owned();
    let wall = training_wall_s(&args.run.join("log.csv"), trainer.episodes_done())?;
    let episodes = trainer.episodes_done().to_string();
    let train_seed = trainer.ppo.seed.to_string();
    let mission_seed = trainer.mission.seed.to_string();
    let vary = serde_json::to_string(&trainer.vary)?;
    let view_reach = trainer.mission.view_reach().to_string();
    // The net's widths (also in its initializers' shapes), for readers of the metadata.
    let widths = serde_json::to_string(&trainer.ppo.widths)?;
    // The imitation warm start, if the run had one (run.json; `null` otherwise).
    let imitation = run_info["imitation"].clone();
    let imitation_text = imitation.to_string();
    // The checkpoint the run's nets started from (`--init`), if any.
    let init = run_info["init"].clone();
    let init_text = init.to_string();
    if let Some(dir) = out.parent() {
        std::fs::create_dir_all(dir)?;
    }
    argus_onnx::write_policy(
        &trainer.policy,
        &out,
        &[
            ("argus.episodes", &episodes),
            ("argus.train_seed", &train_seed),
            ("argus.mission_seed", &mission_seed),
            ("argus.vary", &vary),
            ("argus.widths", &widths),
            ("argus.imitation", &imitation_text),
            ("argus.init", &init_text),
            ("argus.commit", &commit),
            (argus_onnx::VIEW_REACH_KEY, &view_reach),
        ],
    )?;
    // Evaluate what was written, through ONNX Runtime: the same path uav_node will take.
    let eval_config = MissionConfig {
        seed: 0,
        ..trainer.mission.clone()
    };
    let policy = PolicyArg::Onnx(out.clone()).load(Exec::Sample)?;
    policy.check(&eval_config)?;
    let summary = MetricsSummary::of(&evaluate(&eval_config, &policy, args.eval_episodes)?);
    let greedy = PolicyArg::Onnx(out.clone()).load(Exec::Greedy)?;
    let greedy_summary = MetricsSummary::of(&evaluate(&eval_config, &greedy, args.eval_episodes)?);
    let meta = serde_json::json!({
        "model": out,
        "scenario": trainer.mission,
        "vary": trainer.vary,
        "imitation": imitation,
        "init": init,
        "ppo": trainer.ppo,
        "episodes": trainer.episodes_done(),
        "training_wall_s": wall,
        "commit": commit,
        "evaluation": {
            "episodes": args.eval_episodes,
            "seeds": format!("0..{}", args.eval_episodes),
            "exec": "sample",
            "eta": summary.eta,
            "sigma": summary.sigma,
            "beta": summary.beta,
        },
        "evaluation_greedy": {
            "episodes": args.eval_episodes,
            "seeds": format!("0..{}", args.eval_episodes),
            "exec": "greedy",
            "eta": greedy_summary.eta,
            "sigma": greedy_summary.sigma,
            "beta": greedy_summary.beta,
        },
    });
    std::fs::write(&meta_path, serde_json::to_string_pretty(&meta)? + "\n")?;
    println!(
        "wrote {} and {}: {} episodes, sampled {summary}; greedy {greedy_summary}",
        out.display(),
        meta_path.display(),
        trainer.episodes_done(),
    );
    Ok(())
}
