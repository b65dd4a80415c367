//! Kickstarting: during PPO the policy loss also pulls towards a teacher's moves, with a weight
//! that falls linearly to 0; bad settings name their field.

use argus_core::{
    Action, ActionSelection, AgentView, Mission, MissionConfig, Policy, PolicyFactory, Rng,
};
use argus_trainer::{NetPolicyFactory, PpoConfig, Trainer};
use std::sync::Arc;

mod common;
use common::small;

/// Always stays: a teacher the policy can match exactly.
struct Stay;

impl Policy for Stay {
    fn act(&mut self, _: &AgentView<'_>, _: &mut Rng) -> Action {
        Action::STAY
    }
}

fn stay(_: &MissionConfig, _: u16) -> Box<dyn Policy> {
    Box::new(Stay)
}

fn kickstarted(weight: f64, teacher_episodes: u64, episodes: u64) -> (MissionConfig, PpoConfig) {
    let (m, p) = small();
    let p = PpoConfig {
        episodes,
        lr_policy: 3e-3,
        teacher: Some("stay".into()),
        teacher_weight: weight,
        teacher_episodes,
        ..p
    };
    (m, p)
}

/// Share of the UAV-steps of one greedy episode in which the UAV did not move.
fn stayed(policy: &argus_nn::Net, mission: &MissionConfig) -> f64 {
    let factory = NetPolicyFactory {
        net: Arc::new(policy.clone()),
        selection: ActionSelection::Greedy,
    };
    let e = Mission::run(mission.clone(), &factory as &dyn PolicyFactory).unwrap();
    let moves = e.tracks.windows(2).flat_map(|w| w[0].iter().zip(&w[1]));
    let (n, still) = moves.fold((0, 0), |(n, s), (a, b)| (n + 1, s + usize::from(a == b)));
    still as f64 / n as f64
}

#[test]
fn a_kickstarted_policy_learns_the_teachers_moves_and_plain_ppo_does_not() {
    let (m, p) = kickstarted(5.0, 1000, 20);
    let mut t = Trainer::new(m.clone(), p).unwrap();
    t.set_teacher(Box::new(stay));
    let mut ce = Vec::new();
    while !t.is_done() {
        ce.push(t.update().teacher_cross_entropy);
    }
    let (first, last) = (ce[0], *ce.last().unwrap());
    assert!(
        last < 0.3 && last < first / 3.0,
        "cross-entropy {first} -> {last}"
    );
    let eval = MissionConfig { seed: 77, ..m };
    let with = stayed(&t.policy, &eval);
    assert!(with > 0.9, "kickstarted: stayed {with}");
    let (m, p) = kickstarted(0.0, 1000, 20);
    let mut plain = Trainer::new(m, p).unwrap();
    while !plain.is_done() {
        assert_eq!(plain.update().teacher_cross_entropy, 0.0);
    }
    let without = stayed(&plain.policy, &eval);
    assert!(without < 0.5, "plain PPO: stayed {without}");
}

#[test]
fn the_teacher_weight_falls_linearly_to_zero() {
    let (m, p) = kickstarted(2.0, 4, 6);
    assert_eq!(p.teacher_weight_at(0), 2.0);
    assert_eq!(p.teacher_weight_at(1), 1.5);
    assert_eq!(p.teacher_weight_at(4), 0.0);
    assert_eq!(p.teacher_weight_at(100), 0.0);
    let mut t = Trainer::new(m, p).unwrap();
    t.set_teacher(Box::new(stay));
    let stats: Vec<_> = (0..6).map(|_| t.update()).collect();
    let weights: Vec<f64> = stats.iter().map(|s| s.teacher_weight).collect();
    assert_eq!(weights, [2.0, 1.5, 1.0, 0.5, 0.0, 0.0]);
    assert!(stats[..4].iter().all(|s| s.teacher_cross_entropy > 0.0));
    assert!(stats[4..].iter().all(|s| s.teacher_cross_entropy == 0.0));
    // Without a teacher the weight is 0 whatever the settings say.
    let (_, p) = small();
    assert_eq!(p.teacher_weight_at(0), 0.0);
}

#[test]
fn bad_kickstarting_settings_name_their_field() {
    for (weight, teacher, episodes, field) in [
        (-1.0, Some("stay"), 10, "teacher_weight"),
        (f64::NAN, Some("stay"), 10, "teacher_weight"),
        (1.0, None, 10, "teacher"),
        (1.0, Some("stay"), 0, "teacher_episodes"),
    ] {
        let (m, p) = kickstarted(weight, episodes, 3);
        let p = PpoConfig {
            teacher: teacher.map(Into::into),
            ..p
        };
        let e = Trainer::new(m, p).err().expect("refused");
        assert!(e.to_string().contains(&format!("`{field}`")), "{e}");
    }
    let (m, p) = kickstarted(0.0, 10, 3);
    let p = PpoConfig {
        teacher_min_uavs: 12,
        ..p
    };
    let e = Trainer::new(m, p).err().expect("refused");
    assert!(e.to_string().contains("`teacher_min_uavs` = 12"), "{e}");
}

#[test]
fn kickstarting_can_be_kept_to_the_many_uav_missions() {
    use argus_trainer::scenarios::{self, Varied};
    let (m, p) = kickstarted(1.0, 1000, 8);
    let p = PpoConfig {
        teacher_min_uavs: 3,
        ..p
    };
    let vary = vec![Varied::parse("7=2..4").unwrap()];
    let mut t = Trainer::with_ranges(m.clone(), vary.clone(), p.clone()).unwrap();
    t.set_teacher(Box::new(stay));
    let (mut kicked, mut plain) = (0, 0);
    for k in 0..p.episodes {
        let uavs = scenarios::draw(&m, &vary, p.seed, k).uavs;
        let s = t.update();
        if uavs >= 3 {
            assert_eq!(s.teacher_weight, p.teacher_weight_at(k), "{uavs} UAVs");
            assert!(s.teacher_cross_entropy > 0.0, "{uavs} UAVs");
            kicked += 1;
        } else {
            assert_eq!(s.teacher_weight, 0.0, "{uavs} UAVs");
            assert_eq!(s.teacher_cross_entropy, 0.0, "{uavs} UAVs");
            plain += 1;
        }
    }
    assert!(kicked > 0 && plain > 0, "{kicked} kickstarted, {plain} not");
}
