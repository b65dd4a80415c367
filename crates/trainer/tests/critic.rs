//! The team critic (`--critic team`): the value net reads the team views, the policy's
//! rollouts are unchanged, and the choice travels with checkpoints.

use argus_trainer::{Critic, PpoConfig, Trainer};

mod common;
use common::small;

#[test]
fn the_team_critic_changes_the_value_net_and_not_the_rollout() {
    let (m, p) = small();
    let mut own = Trainer::new(m.clone(), p.clone()).unwrap();
    let team_ppo = PpoConfig {
        critic: Critic::Team,
        ..p
    };
    let mut team = Trainer::new(m, team_ppo).unwrap();
    assert_eq!(own.policy, team.policy);
    assert_eq!(own.value, team.value);
    let (a, b) = (own.update(), team.update());
    // The first rollout is the same policy's: the same moves, the same returns.
    assert_eq!(a.returns, b.returns);
    assert!(b.value_loss.is_finite() && b.value_loss > 0.0);
    assert_ne!(
        a.value_loss, b.value_loss,
        "the value nets read other inputs"
    );
    assert_ne!(own.value, team.value);
}

#[test]
fn the_critic_travels_with_checkpoints_and_a_warm_start_must_match_it() {
    let (m, p) = small();
    let team_ppo = PpoConfig {
        critic: Critic::Team,
        ..p.clone()
    };
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("critic");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("checkpoint.safetensors");
    let mut straight = Trainer::new(m.clone(), team_ppo.clone()).unwrap();
    let mut first = Trainer::new(m.clone(), team_ppo.clone()).unwrap();
    straight.update();
    first.update();
    first.save(&path).unwrap();
    let mut resumed = Trainer::resume(&path, None).unwrap();
    assert_eq!(resumed.ppo.critic, Critic::Team);
    let (a, b) = (straight.update(), resumed.update());
    assert_eq!(a.value_loss, b.value_loss);
    assert_eq!(straight.value, resumed.value);
    // A value net trained on team views is refused by a run whose critic reads its own
    // observation, and taken by one that reads team views.
    let mut own = Trainer::new(m.clone(), p).unwrap();
    let before = own.value.clone();
    let e = own.start_from(&path).unwrap_err().to_string();
    assert!(e.contains("--critic team"), "{e}");
    assert_eq!(own.value, before, "nothing taken");
    let mut team = Trainer::new(m, team_ppo).unwrap();
    team.start_from(&path).unwrap();
    assert_eq!(team.value, first.value);
}
