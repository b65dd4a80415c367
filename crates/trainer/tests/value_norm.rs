//! Value normalisation (`--value-norm`): the value net learns standardised targets, the
//! statistics travel with checkpoints, and a warm start must match the choice.

use argus_trainer::{PpoConfig, ReturnStats, Trainer};

mod common;
use common::small;

fn normalised() -> PpoConfig {
    PpoConfig {
        value_norm: true,
        ..small().1
    }
}

#[test]
fn standardised_targets_change_the_value_net_and_not_the_first_policy_step() {
    let (m, p) = small();
    let mut raw = Trainer::new(m.clone(), p).unwrap();
    let mut norm = Trainer::new(m, normalised()).unwrap();
    let (a, b) = (raw.update(), norm.update());
    assert_eq!(a.returns, b.returns, "the same rollout");
    // Before any statistics the outputs map back unchanged, so the advantages and the
    // policy's step are the same; the value net's targets are not.
    assert_eq!(raw.policy, norm.policy);
    assert_ne!(raw.value, norm.value);
    assert_ne!(a.value_loss, b.value_loss);
    assert_eq!(raw.value_stats(), ReturnStats::default());
    let (mean, sd) = norm.value_stats().mean_sd();
    assert!(mean.is_finite() && sd > 0.0 && (mean, sd) != (0.0, 1.0));
    // From the second update on the advantages read the mapped-back values.
    raw.update();
    norm.update();
    assert_ne!(raw.policy, norm.policy);
}

#[test]
fn the_statistics_travel_with_checkpoints_and_a_warm_start_must_match_them() {
    let (m, p) = small();
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("value_norm");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("checkpoint.safetensors");
    let mut straight = Trainer::new(m.clone(), normalised()).unwrap();
    let mut first = Trainer::new(m.clone(), normalised()).unwrap();
    for _ in 0..2 {
        straight.update();
        first.update();
    }
    first.save(&path).unwrap();
    let mut resumed = Trainer::resume(&path, None).unwrap();
    assert_eq!(resumed.value_stats(), first.value_stats());
    let (a, b) = (straight.update(), resumed.update());
    assert_eq!(a.policy_loss, b.policy_loss);
    assert_eq!(a.value_loss, b.value_loss);
    assert_eq!(straight.policy, resumed.policy);
    assert_eq!(straight.value, resumed.value);
    // A value net of standardised targets is refused by a run on raw targets, and taken,
    // with its statistics, by one on standardised targets.
    let mut raw = Trainer::new(m.clone(), p).unwrap();
    let before = raw.value.clone();
    let e = raw.start_from(&path).unwrap_err().to_string();
    assert!(e.contains("pass --value-norm"), "{e}");
    assert_eq!(raw.value, before, "nothing taken");
    let raw_path = dir.join("raw.safetensors");
    raw.save(&raw_path).unwrap();
    let e = Trainer::new(m.clone(), normalised())
        .unwrap()
        .start_from(&raw_path)
        .unwrap_err()
        .to_string();
    assert!(e.contains("leave out --value-norm"), "{e}");
    let mut warm = Trainer::new(m, normalised()).unwrap();
    warm.start_from(&path).unwrap();
    assert_eq!(warm.value, first.value);
    assert_eq!(warm.value_stats(), first.value_stats());
}
