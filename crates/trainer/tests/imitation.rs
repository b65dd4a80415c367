//! The imitation warm start: the student learns the teacher's moves, the teacher's own play is
//! reproduced exactly when the student plays no move, and the same seed gives the same nets.

use argus_core::{evaluate, Action, AgentView, MissionConfig, Policy, PolicyFactory, Rng};
use argus_trainer::imitation::IMITATION_SEED_OFFSET;
use argus_trainer::{Imitation, ImitationConfig, Trainer};
use rand::Rng as _;

mod common;
use common::small;

fn imitation(episodes: u64, student_share: f64) -> ImitationConfig {
    ImitationConfig {
        teacher: "test".into(),
        episodes,
        envs: 2,
        epochs: 4,
        lr: 3e-3,
        student_share,
    }
}

/// Always stays: a teacher the student can match exactly.
struct Stay;

impl Policy for Stay {
    fn act(&mut self, _: &AgentView<'_>, _: &mut Rng) -> Action {
        Action::STAY
    }
}

/// A valid move drawn from the UAV's own stream.
struct Wander;

impl Policy for Wander {
    fn act(&mut self, view: &AgentView<'_>, rng: &mut Rng) -> Action {
        let valid: Vec<Action> = view.valid_actions().collect();
        valid[rng.random_range(0..valid.len())]
    }
}

fn stay() -> impl PolicyFactory {
    |_: &MissionConfig, _: u16| Box::new(Stay) as Box<dyn Policy>
}

fn wander() -> impl PolicyFactory {
    |_: &MissionConfig, _: u16| Box::new(Wander) as Box<dyn Policy>
}

#[test]
fn the_student_learns_the_teachers_moves() {
    let (m, p) = small();
    let mut t = Trainer::new(m, p).unwrap();
    let mut phase = Imitation::new(imitation(24, 0.5)).unwrap();
    let mut rounds = Vec::new();
    while !phase.is_done() {
        rounds.push(phase.round(&mut t, &stay()));
    }
    assert_eq!(rounds.len(), 12);
    assert_eq!(rounds.last().unwrap().episodes, 24);
    let (first, last) = (&rounds[0], rounds.last().unwrap());
    assert!(
        last.cross_entropy < 0.2 && last.cross_entropy < first.cross_entropy / 5.0,
        "cross-entropy {} -> {}",
        first.cross_entropy,
        last.cross_entropy
    );
    assert!(last.agreement > 0.95, "agreement {}", last.agreement);
    assert!(last.value_loss.is_finite());
}

#[test]
fn without_student_moves_the_episodes_are_the_teachers() {
    let (m, p) = small();
    let mut t = Trainer::new(m.clone(), p).unwrap();
    let mut phase = Imitation::new(imitation(2, 0.0)).unwrap();
    let s = phase.round(&mut t, &wander());
    let teacher_alone = evaluate(
        &MissionConfig {
            seed: m.seed + IMITATION_SEED_OFFSET,
            ..m
        },
        &wander(),
        2,
    )
    .unwrap();
    let eta = teacher_alone.iter().map(|x| x.eta).sum::<f64>() / 2.0;
    let beta = teacher_alone.iter().map(|x| x.beta).sum::<f64>() / 2.0;
    assert_eq!(s.eta, eta);
    assert_eq!(s.beta, beta);
}

#[test]
fn the_same_seed_gives_the_same_imitation_and_ppo_goes_on_from_it() {
    let run = || {
        let (m, p) = small();
        let mut t = Trainer::new(m, p).unwrap();
        let mut phase = Imitation::new(imitation(4, 0.5)).unwrap();
        while !phase.is_done() {
            phase.round(&mut t, &wander());
        }
        t
    };
    let (mut a, b) = (run(), run());
    assert_eq!(a.policy, b.policy);
    assert_eq!(a.value, b.value);
    let (m, p) = small();
    assert_ne!(a.policy, Trainer::new(m, p).unwrap().policy);
    let before = a.policy.clone();
    let s = a.update();
    assert_ne!(a.policy, before);
    assert!(s.value_loss.is_finite());
    assert_eq!(
        a.episodes_done(),
        1,
        "imitation episodes are not PPO episodes"
    );
}

#[test]
fn bad_imitation_settings_name_their_field() {
    for (config, field) in [
        (imitation(0, 0.5), "episodes"),
        (
            ImitationConfig {
                envs: 0,
                ..imitation(4, 0.5)
            },
            "envs",
        ),
        (
            ImitationConfig {
                epochs: 0,
                ..imitation(4, 0.5)
            },
            "epochs",
        ),
        (
            ImitationConfig {
                lr: f64::NAN,
                ..imitation(4, 0.5)
            },
            "lr",
        ),
        (imitation(4, 1.5), "student_share"),
    ] {
        let e = Imitation::new(config).err().expect("must be refused");
        assert!(e.starts_with(field), "{e}");
    }
}
