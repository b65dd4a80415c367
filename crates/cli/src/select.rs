//! `argus select`: chooses a training run's checkpoint on validation seeds. Every checkpoint
//! in the run folder (every `*.safetensors`: `checkpoint-N`, `checkpoint`, `best`,
//! `imitation`, and any copy kept beside them) runs greedily at the 20 points of Figs. 7-10 on
//! seeds 600000.. (the validation seeds of `argus train`, more of them; `--first-seed` names
//! another block), beside PAMTS and A-CMOMMT on the same seeds. The choice is the
//! checkpoint that meets all three targets (eta at least the better baseline's, sigma below
//! both, beta above both) at the most points, ties going to the best mean eta margin over the
//! better baseline.

use crate::train::TRAIN_SEED_OFFSET;
use crate::validation::{Validation, ValidationRow, VALIDATION_SEED};
use anyhow::{bail, Context, Result};
use argus_trainer::Trainer;
use clap::Args;
use serde::Serialize;
use std::path::PathBuf;

/// Options of `argus select`.
#[derive(Args, Debug)]
pub struct SelectArgs {
    /// Training run folder.
    #[arg(long, default_value = "runs/train")]
    pub run: PathBuf,
    /// Validation episodes per sweep point.
    #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u32).range(1..))]
    pub episodes: u32,
    /// First validation seed. A second stage on seeds of its own (e.g. 700000) scores the
    /// finalists of a first without the luck that chose them on the first's seeds.
    #[arg(long, default_value_t = VALIDATION_SEED)]
    pub first_seed: u64,
}

/// Lowest `--first-seed`: the evaluation tables play seeds 0.. and stay below.
pub const LOWEST_VALIDATION_SEED: u64 = 100_000;

/// One checkpoint's validation.
#[derive(Serialize, Debug, Clone)]
struct Scored {
    checkpoint: String,
    episodes: u64,
    /// Mean over the 20 points of its eta minus the better baseline's.
    margin: f64,
    /// Points where its eta is at least the better baseline's.
    points_ahead: usize,
    /// Points where it also has the lower sigma and the higher beta of both baselines.
    points_all_three: usize,
}

/// The checkpoint meeting all three targets at the most points, ties going to the best mean
/// eta margin.
fn choose(scored: &[Scored]) -> Option<&Scored> {
    scored.iter().max_by(|a, b| {
        a.points_all_three
            .cmp(&b.points_all_three)
            .then(a.margin.total_cmp(&b.margin))
    })
}

/// Runs `argus select`: prints every checkpoint's score, writes `RUN/select.csv` and
/// `RUN/select_points.csv` (the baselines' rows, then each checkpoint's, named by its file).
pub fn run(args: &SelectArgs) -> Result<()> {
    let last = args.first_seed.saturating_add(u64::from(args.episodes));
    if args.first_seed < LOWEST_VALIDATION_SEED || last > TRAIN_SEED_OFFSET {
        bail!(
            "--first-seed {}: the validation seeds {}..{last} must lie in \
             {LOWEST_VALIDATION_SEED}..{TRAIN_SEED_OFFSET}, clear of the evaluation tables' \
             seeds below and the training seeds above",
            args.first_seed,
            args.first_seed
        );
    }
    let mut paths: Vec<PathBuf> = std::fs::read_dir(&args.run)
        .with_context(|| format!("cannot read the run folder {}", args.run.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "safetensors"))
        .collect();
    paths.sort();
    if paths.is_empty() {
        bail!("{} holds no checkpoint (*.safetensors)", args.run.display());
    }
    let mut scored = Vec::new();
    let mut points: Vec<ValidationRow> = Vec::new();
    let mut validation: Option<Validation> = None;
    for path in &paths {
        let trainer = Trainer::resume(path, None)?;
        let v = match &validation {
            Some(v) => v,
            None => {
                let v = Validation::new(&trainer.mission, args.episodes as usize, args.first_seed)?;
                points.extend(v.baseline_rows.iter().cloned());
                validation.insert(v)
            }
        };
        let (mut rows, margin) = v.measure(&trainer.policy, trainer.episodes_done())?;
        let points_ahead = v.points_ahead(&rows);
        let points_all_three = v.points_all_three(&rows);
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        // Checkpoints of one run, or of several, can share an episode count: the points
        // name the checkpoint they measured.
        for r in &mut rows {
            r.policy.clone_from(&name);
        }
        println!(
            "{name}: {} episodes, mean eta margin {margin:+.4}, eta ahead at {points_ahead} of 20 \
             points, all three targets at {points_all_three}",
            trainer.episodes_done()
        );
        points.extend(rows);
        scored.push(Scored {
            checkpoint: name,
            episodes: trainer.episodes_done(),
            margin,
            points_ahead,
            points_all_three,
        });
    }
    crate::sweep::write_csv(&args.run.join("select.csv"), &scored)?;
    crate::sweep::write_csv(&args.run.join("select_points.csv"), &points)?;
    let best = choose(&scored).expect("at least one checkpoint");
    println!(
        "chosen: {} ({} episodes, all three targets at {} points, margin {:+.4}); wrote {}",
        best.checkpoint,
        best.episodes,
        best.points_all_three,
        best.margin,
        args.run.join("select.csv").display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scored(name: &str, margin: f64, points_all_three: usize) -> Scored {
        Scored {
            checkpoint: name.into(),
            episodes: 0,
            margin,
            points_ahead: 0,
            points_all_three,
        }
    }

    #[test]
    fn the_most_points_meeting_all_three_targets_win_then_the_margin() {
        let s = [
            scored("a", 0.01, 3),
            scored("b", -0.02, 5),
            scored("c", -0.01, 5),
            scored("d", 0.03, 4),
        ];
        assert_eq!(choose(&s).unwrap().checkpoint, "c");
        assert!(choose(&[]).is_none());
    }
}
