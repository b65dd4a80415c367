//! `argus average`: the weight average of several checkpoints of one training run (stochastic
//! weight averaging along the run), or with `--across-seeds` of runs that differ only in their
//! training seed (a model soup of fine-tunes from one start), written as a checkpoint that
//! `argus select` scores and `argus export` exports like any other.

use anyhow::{bail, Context, Result};
use argus_nn::Net;
use argus_trainer::{PpoConfig, Trainer};
use clap::Args;
use std::path::PathBuf;

/// Options of `argus average`.
#[derive(Args, Debug)]
pub struct AverageArgs {
    /// Checkpoints to average (two or more, of one run: the same mission, ranges and PPO
    /// settings).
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
}

/// Runs `argus average`.
pub fn run(args: &AverageArgs) -> Result<()> {
    if args.checkpoints.len() < 2 {
        bail!(
            "--checkpoints names {} checkpoint(s); averaging needs at least 2",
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
    let policy = Net::mean(&policies).expect("one run's nets share their shapes");
    let value = Net::mean(&values).expect("one run's nets share their shapes");
    let episodes: Vec<String> = trainers
        .iter()
        .map(|t| t.episodes_done().to_string())
        .collect();
    let mut out = trainers.pop().expect("at least 2");
    out.policy = policy;
    out.value = value;
    out.save(&args.out)?;
    println!(
        "wrote {}: the mean of the checkpoints at {} episodes",
        args.out.display(),
        episodes.join(", ")
    );
    Ok(())
}
