//! `argus train`: PPO on the paper's configuration, with logs, curve, checkpoints and resume.

use crate::validation::{Validation, ValidationRow};
use anyhow::{bail, Context, Result};
use argus_args::ScenarioArgs;
use argus_core::{evaluate, ActionSelection, MetricsSummary};
use argus_nn::Widths;
use argus_plots::{self as plot, Point, Series};
use argus_policies::PolicySpec;
use argus_trainer::{
    Critic, Imitation, ImitationConfig, ImitationStats, NetPolicyFactory, PpoConfig, Trainer,
    UpdateStats, Varied,
};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// Offset of training mission seeds, so that they never meet the evaluation seeds (0, 1, ...).
pub const TRAIN_SEED_OFFSET: u64 = 1_000_000;

/// Options of `argus train`. Every PPO value defaults to the paper's Table 1.
#[derive(Args, Debug)]
pub struct TrainArgs {
    /// Training episodes.
    #[arg(long, default_value_t = 3000)]
    pub episodes: u64,
    /// Episodes collected per update (the paper: 1).
    #[arg(long, default_value_t = 1)]
    pub envs: usize,
    /// Discount factor gamma.
    #[arg(long, default_value_t = 0.99)]
    pub gamma: f64,
    /// GAE lambda (the paper: 1, Monte Carlo returns bootstrapped at the time limit).
    #[arg(long, default_value_t = 1.0)]
    pub gae_lambda: f64,
    /// Surrogate clip range epsilon.
    #[arg(long, default_value_t = 0.1)]
    pub clip: f64,
    /// Policy learning rate.
    #[arg(long, default_value_t = 5e-5)]
    pub lr_policy: f64,
    /// Value learning rate.
    #[arg(long, default_value_t = 1e-3)]
    pub lr_value: f64,
    /// Minibatch size.
    #[arg(long, default_value_t = 64)]
    pub minibatch: usize,
    /// Policy epochs per update (E_pi).
    #[arg(long, default_value_t = 10)]
    pub epochs_policy: u32,
    /// Value epochs per update (E_V).
    #[arg(long, default_value_t = 10)]
    pub epochs_value: u32,
    /// Entropy bonus coefficient.
    #[arg(long, default_value_t = 0.0)]
    pub entropy: f64,
    /// Normalise advantages per update.
    #[arg(long)]
    pub normalize_advantages: bool,
    /// Train the value net on targets standardised by their running statistics
    /// (an extension; docs/model.md §8).
    #[arg(long)]
    pub value_norm: bool,
    /// Factor applied to rewards before computing returns.
    #[arg(long, default_value_t = 1.0)]
    pub reward_scale: f64,
    /// Seed of the trainer's stream (weights, sampling, shuffling).
    #[arg(long, default_value_t = 0)]
    pub train_seed: u64,
    /// Log (stdout and log.csv) every this many episodes.
    #[arg(long, default_value_t = 100)]
    pub log_every: u64,
    /// Write a checkpoint every this many episodes (a multiple of --log-every).
    #[arg(long, default_value_t = 100)]
    pub checkpoint_every: u64,
    /// Also keep the checkpoint as checkpoint-EPISODES.safetensors every this many episodes
    /// (a multiple of --checkpoint-every; 0: keep none), to export any of them later. About
    /// 9 MB each.
    #[arg(long, default_value_t = 500)]
    pub keep_every: u64,
    /// Run folder: log.csv, curve.png, checkpoint.safetensors, policy weights.
    #[arg(long, default_value = "runs/train")]
    pub out: PathBuf,
    /// Continue from OUT/checkpoint.safetensors (the PPO settings come from the checkpoint;
    /// --episodes may extend the schedule).
    #[arg(long)]
    pub resume: bool,
    /// Replace a run already in OUT (its files are removed first) instead of refusing.
    #[arg(long, conflicts_with = "resume")]
    pub force: bool,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Episodes of the final evaluation (seeds 0..).
    #[arg(long, default_value_t = 50)]
    pub eval_episodes: usize,
    /// Draw each update's mission across a swept parameter's range, as KEY=LO..HI with the
    /// sweep's key (7: uavs, 8: steps, 9: grid side, 10: comm_range), repeatable; `sweeps`
    /// names all four at the ranges of the paper's sweeps (7=2..20, 8=100..500, 9=25..125,
    /// 10=0..20). One family is drawn per update, the rest of the mission stays as given.
    #[arg(long, value_name = "KEY=LO..HI|sweeps", value_parser = parse_vary)]
    pub vary: Vec<Vec<Varied>>,
    /// Validate every this many episodes (0: never): the policy, greedy, at every point of
    /// Figs. 7-10 on seeds 600000.., against PAMTS and A-CMOMMT on the same seeds; writes
    /// validation.csv, validation.png and best.safetensors (the best mean margin so far).
    #[arg(long, default_value_t = 200)]
    pub validate_every: u64,
    /// Validation episodes per sweep point.
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u32).range(1..))]
    pub validation_episodes: u32,
    /// Warm start by imitation (off by default): before PPO, the policy learns this baseline's
    /// moves and the value net the returns of the episodes it leads (behaviour cloning with
    /// DAgger's mixing, on the training missions and ranges, seeds offset by another
    /// 1,000,000). Writes imitation.csv and imitation.safetensors, and validates once after.
    #[arg(long, value_name = "POLICY")]
    pub imitate: Option<PolicySpec>,
    /// Imitation episodes.
    #[arg(long, default_value_t = 400)]
    pub imitate_episodes: u64,
    /// Imitation episodes collected per round.
    #[arg(long, default_value_t = 4)]
    pub imitate_envs: usize,
    /// Passes over each imitation round's samples.
    #[arg(long, default_value_t = 4)]
    pub imitate_epochs: u32,
    /// Adam learning rate of both nets during imitation.
    #[arg(long, default_value_t = 1e-3)]
    pub imitate_lr: f64,
    /// Probability that a move played during imitation is the student's own sample.
    #[arg(long, default_value_t = 0.5)]
    pub imitate_student_share: f64,
    /// Warm start from the policy and value weights of a trainer checkpoint (a run's
    /// checkpoint or an `argus average` output), or from the policy of an ONNX model that
    /// `argus export` wrote (a file ending in `.onnx`, such as models/policy.onnx; the value
    /// net then starts fresh: `--epochs-policy 0` trains it alone first). The optimisers,
    /// settings and episode count start afresh. Not with --resume or --imitate.
    #[arg(long, value_name = "CHECKPOINT")]
    pub init: Option<PathBuf>,
    /// Kickstarting (off by default): during PPO the policy loss also pulls towards this
    /// baseline's moves, by cross-entropy weighted --kickstart-weight at the first PPO episode
    /// and falling linearly to 0 over --kickstart-episodes. Comes from the checkpoint when
    /// resuming.
    #[arg(long, value_name = "POLICY")]
    pub kickstart: Option<PolicySpec>,
    /// Weight of the kickstarting cross-entropy at the first PPO episode.
    #[arg(long, default_value_t = 1.0)]
    pub kickstart_weight: f64,
    /// PPO episodes over which the kickstarting weight falls to 0.
    #[arg(long, default_value_t = 1000)]
    pub kickstart_episodes: u64,
    /// Kickstart only the episodes of at least this many UAVs (0, the default: all), such as
    /// the many-UAV missions of `--vary sweeps`.
    #[arg(long, default_value_t = 0)]
    pub kickstart_min_uavs: u32,
    /// Kickstart only the missions whose value of this swept parameter lies in the range
    /// (repeatable: any of them; none, the default: all), such as `10=15..20`, the long
    /// communication ranges of `--vary sweeps`. Keys and ranges as --vary.
    #[arg(long, value_name = "KEY=LO..HI", value_parser = parse_scope)]
    pub kickstart_scope: Vec<Varied>,
    /// Anchoring (0, the default: off): in the updates kickstarting leaves out (every update
    /// without --kickstart), the policy loss also adds this weight times KL(anchor ||
    /// policy), the anchor being the policy as PPO started (its --init), so that a fine-tune
    /// aimed at part of the range keeps its moves on the rest. Comes from the checkpoint when
    /// resuming.
    #[arg(long, default_value_t = 0.0)]
    pub anchor_weight: f64,
    /// What the value net sees: `own`, the UAV's observation (the paper), or `team`, a
    /// centralised critic's view of the whole grid's truth at the same shape (training only;
    /// the policy still sees its own observation). Comes from the checkpoint when resuming.
    #[arg(long, value_name = "own|team")]
    pub critic: Option<Critic>,
    /// Conv output channels of both nets (1..=64; the paper: 4). Defaults to the --init
    /// file's, else the paper's; comes from the checkpoint when resuming.
    #[arg(long)]
    pub conv_channels: Option<usize>,
    /// Units of each hidden layer of both nets (1..=2048; the paper: 200). Defaults to the
    /// --init file's, else the paper's; comes from the checkpoint when resuming.
    #[arg(long)]
    pub hidden: Option<usize>,
    /// Mission of the training episodes; its seed is offset by 1,000,000.
    #[command(flatten)]
    pub scenario: ScenarioArgs,
}

/// One row of log.csv: the episodes since the previous row.
#[derive(Serialize, Deserialize, Debug, Clone)]
pub struct LogRow {
    /// Episodes trained when the row was written.
    pub episodes: u64,
    /// Mean per-episode return (averaged over UAVs).
    pub return_mean: f64,
    /// Variance of the per-episode return.
    pub return_var: f64,
    /// Mean policy loss.
    pub policy_loss: f64,
    /// Mean value loss.
    pub value_loss: f64,
    /// Mean approximate KL.
    pub approx_kl: f64,
    /// Mean clip fraction.
    pub clip_fraction: f64,
    /// Mean policy entropy.
    pub entropy: f64,
    /// Mean kickstarting weight (0 without a teacher).
    #[serde(default)]
    pub teacher_weight: f64,
    /// Mean cross-entropy of the teacher's moves under the policy.
    #[serde(default)]
    pub teacher_cross_entropy: f64,
    /// Mean anchoring weight (0 without anchoring).
    #[serde(default)]
    pub anchor_weight: f64,
    /// Mean KL(anchor || policy) of the move probabilities.
    #[serde(default)]
    pub anchor_kl: f64,
    /// Mean eta of the training episodes.
    pub eta: f64,
    /// Mean sigma of the training episodes.
    pub sigma: f64,
    /// Mean beta of the training episodes.
    pub beta: f64,
    /// Sample-gradients per second (both nets).
    pub gradients_per_s: f64,
    /// Wall time since the start (or resume) of this process.
    pub wall_s: f64,
}

fn parse_vary(text: &str) -> Result<Vec<Varied>, String> {
    if text == "sweeps" {
        return Ok(Varied::paper_ranges());
    }
    Varied::parse(text)
        .map(|v| vec![v])
        .map_err(|e| e.to_string())
}

fn parse_scope(text: &str) -> Result<Varied, String> {
    Varied::parse(text)
        .map_err(|e| format!("invalid --kickstart-scope `{}`: {}", e.given, e.reason))
}

/// The best validation so far (`best.json` beside `best.safetensors`).
#[derive(Serialize, Deserialize, Debug, Clone)]
struct Best {
    episodes: u64,
    /// Mean over the sweep points of eta minus the best of PAMTS and A-CMOMMT.
    margin: f64,
}

/// The PPO settings of `a`; widths not given there are `init`'s (the widths of the file a
/// run starts from), else the paper's.
fn ppo_config(a: &TrainArgs, init: Option<Widths>) -> PpoConfig {
    let init = init.unwrap_or(Widths::PAPER);
    PpoConfig {
        episodes: a.episodes,
        envs: a.envs,
        gamma: a.gamma,
        gae_lambda: a.gae_lambda,
        clip: a.clip,
        lr_policy: a.lr_policy,
        lr_value: a.lr_value,
        minibatch: a.minibatch,
        epochs_policy: a.epochs_policy,
        epochs_value: a.epochs_value,
        entropy: a.entropy,
        normalize_advantages: a.normalize_advantages,
        value_norm: a.value_norm,
        reward_scale: a.reward_scale,
        seed: a.train_seed,
        teacher: a.kickstart.map(|t| t.name().to_owned()),
        teacher_weight: if a.kickstart.is_some() {
            a.kickstart_weight
        } else {
            0.0
        },
        teacher_episodes: a.kickstart_episodes,
        teacher_min_uavs: a.kickstart_min_uavs,
        teacher_scope: a.kickstart_scope.clone(),
        anchor_weight: a.anchor_weight,
        critic: a.critic.unwrap_or_default(),
        widths: Widths {
            conv_channels: a.conv_channels.unwrap_or(init.conv_channels),
            hidden: a.hidden.unwrap_or(init.hidden),
        },
    }
}

fn summarise(window: &[UpdateStats], wall_s: f64) -> LogRow {
    let returns: Vec<f64> = window
        .iter()
        .flat_map(|s| s.returns.iter().copied())
        .collect();
    let n = returns.len().max(1) as f64;
    let mean = returns.iter().sum::<f64>() / n;
    let var = returns.iter().map(|r| (r - mean) * (r - mean)).sum::<f64>() / n;
    let k = window.len().max(1) as f64;
    let avg = |f: fn(&UpdateStats) -> f64| window.iter().map(f).sum::<f64>() / k;
    LogRow {
        episodes: window.last().map_or(0, |s| s.episodes),
        return_mean: mean,
        return_var: var,
        policy_loss: avg(|s| s.policy_loss),
        value_loss: avg(|s| s.value_loss),
        approx_kl: avg(|s| s.approx_kl),
        clip_fraction: avg(|s| s.clip_fraction),
        entropy: avg(|s| s.entropy),
        teacher_weight: avg(|s| s.teacher_weight),
        teacher_cross_entropy: avg(|s| s.teacher_cross_entropy),
        anchor_weight: avg(|s| s.anchor_weight),
        anchor_kl: avg(|s| s.anchor_kl),
        eta: avg(|s| s.eta),
        sigma: avg(|s| s.sigma),
        beta: avg(|s| s.beta),
        gradients_per_s: avg(|s| s.gradients_per_s),
        wall_s,
    }
}

fn read_rows<T: serde::de::DeserializeOwned>(path: &Path) -> Result<Vec<T>> {
    if !path.exists() {
        return Ok(Vec::new());
    }
    let mut r =
        csv::Reader::from_path(path).with_context(|| format!("reading {}", path.display()))?;
    Ok(r.deserialize().collect::<Result<_, _>>()?)
}

fn read_log(path: &Path, upto: u64) -> Result<Vec<LogRow>> {
    Ok(read_rows(path)?
        .into_iter()
        .filter(|row: &LogRow| row.episodes <= upto)
        .collect())
}

fn plot_curve(path: &Path, rows: &[LogRow]) -> Result<()> {
    let series = [Series {
        name: "return (mean +- std over the window)".into(),
        points: rows
            .iter()
            .map(|r| Point {
                x: r.episodes as f64,
                mean: r.return_mean,
                se: r.return_var.sqrt(),
            })
            .collect(),
    }];
    plot::line_chart(
        path,
        "PPO training: per-episode return averaged over UAVs",
        "episodes",
        "return",
        &series,
    )
}

/// A progress bar over `len` units named `unit`, with elapsed time, ETA and a message.
fn progress_bar(len: u64, unit: &str) -> ProgressBar {
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template(&format!(
            "{{bar:30}} {{pos}}/{{len}} {unit}, {{elapsed}} elapsed, ETA {{eta}}  {{msg}}"
        ))
        .expect("valid template"),
    );
    bar
}

/// The imitation phase that `--imitate teacher` and its settings ask for.
fn imitation_phase(args: &TrainArgs, teacher: PolicySpec) -> Result<Imitation> {
    Imitation::new(ImitationConfig {
        teacher: teacher.name().to_owned(),
        episodes: args.imitate_episodes,
        envs: args.imitate_envs,
        epochs: args.imitate_epochs,
        lr: args.imitate_lr,
        student_share: args.imitate_student_share,
    })
    .map_err(|e| anyhow::anyhow!("imitation setting out of range (flag --imitate-<setting>): {e}"))
}

/// Plays the imitation phase to its end, logging each round to imitation.csv; then writes the
/// imitated nets to imitation.safetensors.
fn imitate(
    out: &Path,
    trainer: &mut Trainer,
    phase: &mut Imitation,
    teacher: PolicySpec,
) -> Result<()> {
    let bar = progress_bar(phase.config.episodes, "imitation episodes");
    let mut rows: Vec<ImitationStats> = Vec::new();
    while !phase.is_done() {
        let s = phase.round(trainer, &teacher);
        bar.set_position(s.episodes);
        bar.set_message(format!(
            "agreement {:.3}, cross-entropy {:.3}, eta {:.3}",
            s.agreement, s.cross_entropy, s.eta
        ));
        rows.push(s);
        crate::sweep::write_csv(&out.join("imitation.csv"), &rows)?;
    }
    bar.finish_and_clear();
    if let Some(s) = rows.last() {
        println!(
            "imitated {teacher} for {} episodes: agreement {:.3}, cross-entropy {:.3}, value loss {:.3}",
            s.episodes, s.agreement, s.cross_entropy, s.value_loss
        );
    }
    trainer.save(&out.join("imitation.safetensors"))?;
    Ok(())
}

/// Validates the policy after `done` episodes: appends its rows, rewrites validation.csv and
/// validation.png, and keeps best.safetensors and best.json when its margin is the best so far.
/// Returns the progress message.
fn validate(
    v: &Validation,
    trainer: &Trainer,
    done: u64,
    out: &Path,
    rows: &mut Vec<ValidationRow>,
    best: &mut Option<Best>,
) -> Result<String> {
    let (new_rows, margin) = v.measure(&trainer.policy, done)?;
    rows.extend(new_rows);
    let mut all = v.baseline_rows.clone();
    all.extend(rows.iter().cloned());
    crate::sweep::write_csv(&out.join("validation.csv"), &all)?;
    v.plot(&out.join("validation.png"), rows)?;
    if best.as_ref().is_none_or(|b| margin > b.margin) {
        trainer.save(&out.join("best.safetensors"))?;
        let b = Best {
            episodes: done,
            margin,
        };
        std::fs::write(out.join("best.json"), serde_json::to_string_pretty(&b)?)?;
        *best = Some(b);
    }
    let b = best.as_ref().expect("set above");
    Ok(format!(
        ", validation margin {margin:+.3} (best {:+.3} at {})",
        b.margin, b.episodes
    ))
}

/// The checks of `argus train`'s flags against each other, made before any file is read:
/// what `run` refuses at once, and what the README's commands are tested against.
pub fn check_flags(args: &TrainArgs) -> Result<()> {
    if args.log_every == 0
        || args.checkpoint_every == 0
        || !args.checkpoint_every.is_multiple_of(args.log_every)
    {
        bail!(
            "--checkpoint-every ({}) must be a positive multiple of --log-every ({})",
            args.checkpoint_every,
            args.log_every
        );
    }
    if !args.keep_every.is_multiple_of(args.checkpoint_every) {
        bail!(
            "--keep-every ({}) must be 0 or a multiple of --checkpoint-every ({})",
            args.keep_every,
            args.checkpoint_every
        );
    }
    if args.init.is_some() && (args.resume || args.imitate.is_some()) {
        bail!("--init starts a fresh run's nets; leave out --resume and --imitate");
    }
    if args.resume && args.imitate.is_some() {
        bail!("--imitate runs before PPO on a fresh run only; leave it out when resuming");
    }
    if args.resume && !args.vary.is_empty() {
        bail!("--vary comes from the checkpoint when resuming; leave it out");
    }
    if args.resume && args.kickstart.is_some() {
        bail!("--kickstart comes from the checkpoint when resuming; leave it out");
    }
    if args.resume && (args.kickstart_min_uavs != 0 || !args.kickstart_scope.is_empty()) {
        bail!(
            "--kickstart-min-uavs and --kickstart-scope come from the checkpoint when resuming; \
             leave them out"
        );
    }
    if args.resume && args.anchor_weight != 0.0 {
        bail!("--anchor-weight comes from the checkpoint when resuming; leave it out");
    }
    if args.resume && args.critic.is_some() {
        bail!("--critic comes from the checkpoint when resuming; leave it out");
    }
    if args.resume && args.value_norm {
        bail!("--value-norm comes from the checkpoint when resuming; leave it out");
    }
    if args.resume && (args.conv_channels.is_some() || args.hidden.is_some()) {
        bail!(
            "--conv-channels and --hidden come from the checkpoint when resuming; leave them out"
        );
    }
    if !args.resume {
        ppo_config(args, None).validate()?;
    }
    Ok(())
}

/// Runs `argus train`.
pub fn run(args: &TrainArgs) -> Result<()> {
    if let Some(n) = args.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .context("cannot set the thread count")?;
    }
    check_flags(args)?;
    // A fresh run's trainer and its warm start are made before --out is touched: a bad
    // setting or a file to start from that does not fit is refused while the folder's
    // earlier run is still there.
    let mut init_policy = None;
    if let Some(init) = &args.init {
        if !init.is_file() || init.starts_with(&args.out) {
            bail!(
                "--init {}: must be a checkpoint or .onnx file outside --out",
                init.display()
            );
        }
        if init.extension().is_some_and(|e| e == "onnx") {
            init_policy = Some(argus_onnx::read_policy_and_reach(init)?);
        }
    }
    let mut imitation = match args.imitate {
        Some(teacher) => Some((teacher, imitation_phase(args, teacher)?)),
        None => None,
    };
    let fresh = if args.resume {
        None
    } else {
        let mut mission = args.scenario.load()?;
        mission.seed = mission.seed.wrapping_add(TRAIN_SEED_OFFSET);
        let vary = args.vary.iter().flatten().cloned().collect();
        let init_widths = match (&args.init, &init_policy) {
            (Some(_), Some((net, _))) => Some(net.widths),
            (Some(init), None) => Some(argus_trainer::checkpoint::checkpoint_widths(init)?),
            (None, _) => None,
        };
        let ppo = ppo_config(args, init_widths);
        let mut trainer = Trainer::with_ranges(mission, vary, ppo)?;
        match (&args.init, init_policy) {
            (Some(init), Some((net, reach))) => trainer.start_policy_from(net, reach, init)?,
            (Some(init), None) => trainer.start_from(init)?,
            (None, _) => {}
        }
        Some(trainer)
    };
    plot::ensure_font()?;
    let holds_a_run = std::fs::read_dir(&args.out).is_ok_and(|mut d| d.next().is_some());
    if holds_a_run && !args.resume {
        if !args.force {
            bail!(
                "--out {} holds a run already: --resume continues it, --force replaces it (its \
                 files are removed first), or name another folder",
                args.out.display()
            );
        }
        std::fs::remove_dir_all(&args.out)
            .with_context(|| format!("cannot remove the old run in {}", args.out.display()))?;
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let checkpoint = args.out.join("checkpoint.safetensors");
    let log_path = args.out.join("log.csv");
    let mut trainer = match fresh {
        Some(trainer) => trainer,
        None => Trainer::resume(&checkpoint, Some(args.episodes))?,
    };
    if let Some(name) = trainer.ppo.teacher.clone() {
        let teacher: PolicySpec = name
            .parse()
            .map_err(|e| anyhow::anyhow!("the checkpoint's kickstarting teacher: {e}"))?;
        trainer.set_teacher(Box::new(teacher));
    }
    if !args.resume {
        let commit = std::process::Command::new("git")
            .args(["rev-parse", "HEAD"])
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_owned())
            .unwrap_or_else(|| "unknown".into());
        let info = serde_json::json!({
            "commit": commit,
            "mission": trainer.mission,
            "vary": trainer.vary,
            "ppo": trainer.ppo,
            "imitation": imitation.as_ref().map(|(_, phase)| &phase.config),
            "init": args.init,
        });
        std::fs::write(
            args.out.join("run.json"),
            serde_json::to_string_pretty(&info)?,
        )?;
    }
    let mut rows = if args.resume {
        read_log(&log_path, trainer.episodes_done())?
    } else {
        Vec::new()
    };
    let validation_path = args.out.join("validation.csv");
    let best_json = args.out.join("best.json");
    let (validation, mut validation_rows, mut best) = if args.validate_every > 0 {
        let v = Validation::new(
            &trainer.mission,
            args.validation_episodes as usize,
            crate::validation::VALIDATION_SEED,
        )?;
        let rows: Vec<ValidationRow> = read_rows(&validation_path)?
            .into_iter()
            .filter(|r: &ValidationRow| {
                r.policy == "policy" && r.episodes <= trainer.episodes_done()
            })
            .collect();
        let best: Option<Best> = if args.resume && best_json.exists() {
            Some(serde_json::from_str(&std::fs::read_to_string(&best_json)?)?)
        } else {
            None
        };
        (
            Some(v),
            rows,
            best.filter(|b| b.episodes <= trainer.episodes_done()),
        )
    } else {
        (None, Vec::new(), None)
    };
    let mut next_validation = trainer
        .episodes_done()
        .checked_div(args.validate_every)
        .map_or(u64::MAX, |k| (k + 1) * args.validate_every);
    let mut margin_msg = String::new();
    if let Some((teacher, phase)) = imitation.as_mut() {
        imitate(&args.out, &mut trainer, phase, *teacher)?;
        if let Some(v) = validation.as_ref() {
            margin_msg = validate(v, &trainer, 0, &args.out, &mut validation_rows, &mut best)?;
            println!("after imitation{margin_msg}");
        }
    }
    let bar = progress_bar(trainer.ppo.episodes, "episodes");
    bar.set_position(trainer.episodes_done());
    let started = Instant::now();
    let resumed_at = trainer.episodes_done();
    let mut window = Vec::new();
    let mut recent_eta = std::collections::VecDeque::new();
    let mut next_log = (trainer.episodes_done() / args.log_every + 1) * args.log_every;
    let mut next_checkpoint =
        (trainer.episodes_done() / args.checkpoint_every + 1) * args.checkpoint_every;
    while !trainer.is_done() {
        let stats = trainer.update();
        bar.set_position(stats.episodes);
        recent_eta.push_back(stats.eta);
        if recent_eta.len() > 20 {
            recent_eta.pop_front();
        }
        let running = recent_eta.iter().sum::<f64>() / recent_eta.len() as f64;
        bar.set_message(format!(
            "eta {running:.3} (last {} updates){margin_msg}",
            recent_eta.len()
        ));
        window.push(stats);
        let done = trainer.episodes_done();
        if let Some(v) = validation
            .as_ref()
            .filter(|_| done >= next_validation || trainer.is_done())
        {
            margin_msg = validate(
                v,
                &trainer,
                done,
                &args.out,
                &mut validation_rows,
                &mut best,
            )?;
            next_validation += args.validate_every;
        }
        if done >= next_log || trainer.is_done() {
            let row = summarise(&window, started.elapsed().as_secs_f64());
            window.clear();
            let mut line = format!(
                "ep {:>5}  return {:>8.2} (var {:>8.2})  pl {:>8.4}  vl {:>8.3}  kl {:.5}  clip {:.3}  ent {:.3}  eta {:.3} sigma {:.3} beta {:.3}  {:.0} grad/s",
                row.episodes, row.return_mean, row.return_var, row.policy_loss, row.value_loss,
                row.approx_kl, row.clip_fraction, row.entropy, row.eta, row.sigma, row.beta,
                row.gradients_per_s
            );
            if row.teacher_weight > 0.0 {
                line += &format!(
                    "  teacher {:.3} (ce {:.3})",
                    row.teacher_weight, row.teacher_cross_entropy
                );
            }
            if row.anchor_weight > 0.0 {
                line += &format!(
                    "  anchor {:.3} (kl {:.4})",
                    row.anchor_weight, row.anchor_kl
                );
            }
            // A hidden bar (no terminal) drops println: print directly then.
            if bar.is_hidden() {
                println!("{line}");
            } else {
                bar.println(line);
            }
            rows.push(row);
            crate::sweep::write_csv(&log_path, &rows)?;
            plot_curve(&args.out.join("curve.png"), &rows)?;
            next_log += args.log_every;
        }
        if done >= next_checkpoint || trainer.is_done() {
            trainer.save(&checkpoint)?;
            // Keep some, so that those points of the curve can be exported.
            if args.keep_every > 0 && (done.is_multiple_of(args.keep_every) || trainer.is_done()) {
                let snapshot = args.out.join(format!("checkpoint-{done}.safetensors"));
                std::fs::copy(&checkpoint, &snapshot)
                    .with_context(|| format!("cannot write {}", snapshot.display()))?;
            }
            next_checkpoint += args.checkpoint_every;
        }
    }
    bar.finish_and_clear();
    let wall = started.elapsed().as_secs_f64();
    let eval_cfg = argus_core::MissionConfig {
        seed: 0,
        ..trainer.mission.clone()
    };
    let factory = NetPolicyFactory {
        net: Arc::new(trainer.policy.clone()),
        selection: ActionSelection::Sample,
    };
    // `--eval-episodes 0` skips the evaluation (the report's `evaluation` is then null).
    let summary = (args.eval_episodes > 0)
        .then(|| evaluate(&eval_cfg, &factory, args.eval_episodes))
        .transpose()?
        .map(|episodes| MetricsSummary::of(&episodes));
    let done = trainer.episodes_done();
    let trained = if resumed_at > 0 {
        format!(
            "trained {} episodes ({resumed_at} to {done})",
            done - resumed_at
        )
    } else {
        format!("trained {done} episodes")
    };
    match &summary {
        Some(summary) => println!(
            "{trained} in {wall:.0} s; evaluation over {} episodes (seeds 0..): {summary}",
            summary.episodes,
        ),
        None => println!("{trained} in {wall:.0} s; no evaluation (--eval-episodes 0)"),
    }
    let report = serde_json::json!({
        "episodes": trainer.episodes_done(),
        "wall_s_this_process": wall,
        "mission": trainer.mission,
        "vary": trainer.vary,
        "best_validation": best,
        "ppo": trainer.ppo,
        "evaluation": summary,
    });
    std::fs::write(
        args.out.join("report.json"),
        serde_json::to_string_pretty(&report)?,
    )?;
    Ok(())
}
