//! `argus average`: the weight average of several checkpoints of one training run (stochastic
//! weight averaging along the run), or with `--across-seeds` of runs that differ only in their
//! training seed (a model soup of fine-tunes from one start), optionally interpolated towards
//! the policy an anchored fine-tune started from (`--anchor-share`), written as a checkpoint
//! that `argus select` scores and `argus export` exports like any other.

use anyhow::{bail, Context, Result};
use argus_nn::Net;
use argus_trainer::{PpoConfig, Trainer};
use clap::Args;
use std::path::PathBuf;

/// Options of `argus average`.
#[derive(Args, Debug)]
pub struct AverageArgs {
    /// Checkpoints to average (two or more, of one run: the same mission, ranges and PPO
    /// settings; one is enough with --anchor-share).
    #[arg(long, value_delimiter = ',', num_args = 1.., required = true)]
    pub checkpoints: Vec<PathBuf>,
    /// The averaged checkpoint written. It carries the last checkpoint's episode count,
    /// optimiser state, random stream and value-target statistics (`--value-norm`), so
    /// `--resume` from it goes on from there with the averaged weights.
    #[arg(long)]
    pub out: PathBuf,
    /// Overwrite OUT if it exists.
    #[arg(long)]
    pub force: bool,
    /// Also average checkpoints of runs that differ only in their training seed
    /// (`--train-seed`): fine-tunes of one start, averaged into a model soup. The result
    /// carries the last checkpoint's seed.
    #[arg(long)]
    pub across_seeds: bool,
    /// Share S of the anchor in the policy written: (1 - S) times the checkpoints' mean plus
    /// S times the anchor they carry, the policy their anchored fine-tune
    /// (`--anchor-weight`) started from (a weight-space ensemble of a fine-tune and its
    /// start). The value net is the checkpoints' mean. 0, the default: no anchor.
    #[arg(long, default_value_t = 0.0)]
    pub anchor_share: f64,
}

/// Runs `argus average`.
pub fn run(args: &AverageArgs) -> Result<()> {
    if !(0.0..1.0).contains(&args.anchor_share) {
        bail!(
            "--anchor-share {}: must be in [0, 1) (the anchor's share of the policy)",
            args.anchor_share
        );
    }
    let least = if args.anchor_share > 0.0 { 1 } else { 2 };
    if args.checkpoints.len() < least {
        bail!(
            "--checkpoints names {} checkpoint(s); averaging needs at least 2 (1 with \
             --anchor-share)",
            args.checkpoints.len()
        );
    }
    let mut trainers = args
        .checkpoints
        .iter()
        .map(|p| Trainer::resume(p, None).with_context(|| format!("reading {}", p.display())))
        .collect::<Result<Vec<_>>>()?;
    // One run: the same mission, ranges and PPO settings, the schedule's length aside (a
    // resumed run may have extended it), and with --across-seeds the seed aside.
    let settings = |t: &Trainer, ignore_seed: bool| PpoConfig {
        episodes: 0,
        seed: if ignore_seed { 0 } else { t.ppo.seed },
        ..t.ppo.clone()
    };
    let same = |a: &Trainer, b: &Trainer, ignore_seed: bool| {
        a.mission == b.mission
            && a.vary == b.vary
            && settings(a, ignore_seed) == settings(b, ignore_seed)
    };
    let first = &trainers[0];
    for (t, path) in trainers.iter().zip(&args.checkpoints).skip(1) {
        if !same(t, first, args.across_seeds) {
            let hint = if same(t, first, true) {
                "; only the training seed differs: --across-seeds averages them"
            } else {
                ""
            };
            bail!(
                "{} is from another run than {} (its mission, ranges or PPO settings differ{hint})",
                path.display(),
                args.checkpoints[0].display()
            );
        }
    }
    if args.out.exists() && !args.force {
        bail!(
            "{} exists: --force overwrites it, or name another --out",
            args.out.display()
        );
    }
    let policies: Vec<&Net> = trainers.iter().map(|t| &t.policy).collect();
    let values: Vec<&Net> = trainers.iter().map(|t| &t.value).collect();
    let mut policy = Net::mean(&policies).expect("one run's nets share their shapes");
    let value = Net::mean(&values).expect("one run's nets share their shapes");
    if args.anchor_share > 0.0 {
        // Fine-tunes of one start carry one anchor.
        let Some(anchor) = first.anchor() else {
            bail!(
                "{} carries no anchor (it was not trained with --anchor-weight); \
                 --anchor-share needs one",
                args.checkpoints[0].display()
            );
        };
        for (t, path) in trainers.iter().zip(&args.checkpoints).skip(1) {
            if t.anchor() != Some(anchor) {
                bail!(
                    "{} carries another anchor than {}: --anchor-share takes fine-tunes of one \
                     start",
                    path.display(),
                    args.checkpoints[0].display()
                );
            }
        }
        let s = args.anchor_share as f32;
        policy = Net::weighted_sum(&[(&policy, 1.0 - s), (anchor, s)])
            .expect("an anchor has its policy's shapes");
    }
    let episodes: Vec<String> = trainers
        .iter()
        .map(|t| t.episodes_done().to_string())
        .collect();
    let mut out = trainers.pop().expect("at least 2");
    out.policy = policy;
    out.value = value;
    out.save(&args.out)?;
    let with_anchor = if args.anchor_share > 0.0 {
        format!(", {} of the way to their anchor", args.anchor_share)
    } else {
        String::new()
    };
    println!(
        "wrote {}: the mean of the checkpoints at {} episodes{with_anchor}",
        args.out.display(),
        episodes.join(", ")
    );
    Ok(())
}
