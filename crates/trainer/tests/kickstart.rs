//! Kickstarting: during PPO the policy loss also pulls towards a teacher's moves, with a weight
//! that falls linearly to 0; anchoring keeps the policy PPO started from where kickstarting
//! does not pull; bad settings name their field.

use argus_core::{
    Action, ActionSelection, AgentView, Mission, MissionConfig, Policy, PolicyFactory, Rng,
};
use argus_trainer::scenarios::{self, Varied};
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
    for (weight, scope, needle) in [
        (
            0.0,
            "10=15..20",
            "`teacher_scope` = 10=15..20: must be empty without a teacher",
        ),
        (
            1.0,
            "loss=0..80",
            "`teacher_scope` = loss=0..80: figure `loss`",
        ),
        (
            1.0,
            "10=20..15",
            "`teacher_scope` = 10=20..15: lo 20 must be <= hi 15",
        ),
    ] {
        let (figure, range) = scope.split_once('=').unwrap();
        let (lo, hi) = range.split_once("..").unwrap();
        let (m, p) = kickstarted(weight, 10, 3);
        let p = PpoConfig {
            teacher_scope: vec![Varied {
                figure: figure.into(),
                lo: lo.parse().unwrap(),
                hi: hi.parse().unwrap(),
            }],
            ..p
        };
        let e = Trainer::new(m, p).err().expect("refused");
        assert!(e.to_string().contains(needle), "{e}");
    }
}

#[test]
fn kickstarting_can_be_kept_to_parts_of_several_ranges() {
    let (m, p) = kickstarted(1.0, 1000, 16);
    let m = MissionConfig {
        comm_range: 1.0,
        ..m
    };
    let p = PpoConfig {
        teacher_scope: vec![
            Varied::parse("10=3..4").unwrap(),
            Varied::parse("7=3..3").unwrap(),
        ],
        ..p
    };
    let vary = vec![
        Varied::parse("7=2..3").unwrap(),
        Varied::parse("10=0..4").unwrap(),
    ];
    let mut t = Trainer::with_ranges(m.clone(), vary.clone(), p.clone()).unwrap();
    t.set_teacher(Box::new(stay));
    let (mut long, mut many, mut plain) = (0, 0, 0);
    for k in 0..p.episodes {
        let mission = scenarios::draw(&m, &vary, p.seed, k);
        let inside = mission.comm_range >= 3.0 || mission.uavs == 3;
        assert_eq!(p.kickstarts(&mission), inside, "{mission:?}");
        let s = t.update();
        let what = format!("M = {}, d_c = {}", mission.uavs, mission.comm_range);
        if inside {
            assert_eq!(s.teacher_weight, p.teacher_weight_at(k), "{what}");
            assert!(s.teacher_cross_entropy > 0.0, "{what}");
            if mission.uavs == 3 {
                many += 1;
            } else {
                long += 1;
            }
        } else {
            assert_eq!(s.teacher_weight, 0.0, "{what}");
            plain += 1;
        }
    }
    assert!(long > 0 && many > 0 && plain > 0, "{long}, {many}, {plain}");
}

/// `p` kickstarting only the missions of at least 3 UAVs, over missions of 2..4 UAVs: the
/// ranges, the settings and a trainer whose teacher stays.
fn kept_to_three_uavs(m: &MissionConfig, p: PpoConfig) -> (Vec<Varied>, PpoConfig, Trainer) {
    let p = PpoConfig {
        teacher_min_uavs: 3,
        ..p
    };
    let vary = vec![Varied::parse("7=2..4").unwrap()];
    let mut t = Trainer::with_ranges(m.clone(), vary.clone(), p.clone()).unwrap();
    t.set_teacher(Box::new(stay));
    (vary, p, t)
}

#[test]
fn kickstarting_can_be_kept_to_the_many_uav_missions() {
    let (m, p) = kickstarted(1.0, 1000, 8);
    let (vary, p, mut t) = kept_to_three_uavs(&m, p);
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

/// Over the states of a seeded random walk: the share in which `a` and `b` pick the same
/// greedy move, and the mean KL(a || b) of their move probabilities.
fn compare_on_walk(a: &argus_nn::Net, b: &argus_nn::Net, mission: &MissionConfig) -> (f64, f64) {
    use argus_nn::{softmax, Workspace, ACTIONS, IN_LEN};
    use rand::{Rng as _, SeedableRng};
    let mut m = Mission::new(mission.clone()).unwrap();
    let uavs = mission.uavs as usize;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let (mut same, mut kl, mut n) = (0, 0.0, 0);
    let mut obs = vec![0.0; uavs * IN_LEN];
    let (mut pa, mut pb) = (vec![0.0; uavs * ACTIONS], vec![0.0; uavs * ACTIONS]);
    let (mut wa, mut wb) = (Workspace::default(), Workspace::default());
    let mut unused = Rng::seed_from_u64(0);
    let mut greedy = |p: &[f32]| ActionSelection::Greedy.choose(p, &mut unused);
    while !m.is_done() {
        m.observe(&mut obs);
        a.forward(&obs, uavs, &mut wa);
        b.forward(&obs, uavs, &mut wb);
        softmax(wa.output(), ACTIONS, &mut pa);
        softmax(wb.output(), ACTIONS, &mut pb);
        for (x, y) in pa.chunks(ACTIONS).zip(pb.chunks(ACTIONS)) {
            same += usize::from(greedy(x) == greedy(y));
            kl += x
                .iter()
                .zip(y)
                .filter(|(&p, _)| p > 0.0)
                .map(|(&p, &q)| f64::from(p) * (f64::from(p).ln() - f64::from(q.max(1e-30)).ln()))
                .sum::<f64>();
            n += 1;
        }
        let actions: Vec<Action> = (0..uavs)
            .map(|_| Action::from_index(rng.random_range(0..9)).unwrap())
            .collect();
        m.step(&actions);
    }
    (same as f64 / n as f64, kl / n as f64)
}

fn anchored(weight: f64, episodes: u64) -> (MissionConfig, PpoConfig) {
    let (m, p) = small();
    let p = PpoConfig {
        episodes,
        lr_policy: 3e-3,
        anchor_weight: weight,
        ..p
    };
    (m, p)
}

#[test]
fn anchoring_keeps_the_starting_policys_greedy_moves_and_plain_ppo_does_not() {
    // A peaked policy to start from (a fresh net's moves are near uniform, its greedy move a
    // tie-break): one kickstarted to stay.
    let (m, p) = kickstarted(0.5, 1000, 6);
    let mut t = Trainer::new(m.clone(), p).unwrap();
    t.set_teacher(Box::new(stay));
    while !t.is_done() {
        t.update();
    }
    let start = t.policy.clone();
    let eval = MissionConfig {
        seed: 77,
        steps: 60,
        uavs: 3,
        ..m
    };
    let mut drift = Vec::new();
    for weight in [5.0, 0.0] {
        let (m, p) = anchored(weight, 20);
        let mut t = Trainer::new(m.clone(), p).unwrap();
        t.start_policy_from(start.clone(), m.view_reach(), std::path::Path::new("start"))
            .unwrap();
        assert!(t.anchor().is_none(), "set by PPO's first update");
        while !t.is_done() {
            let s = t.update();
            assert_eq!((s.teacher_weight, s.teacher_cross_entropy), (0.0, 0.0));
            assert_eq!(s.anchor_weight, weight);
            if weight > 0.0 {
                assert!(s.anchor_kl > 0.0 && s.anchor_kl < 0.5, "{s:?}");
            } else {
                assert_eq!(s.anchor_kl, 0.0);
            }
        }
        if weight > 0.0 {
            assert_eq!(
                t.anchor(),
                Some(&start),
                "the anchor is the starting policy"
            );
        } else {
            assert!(t.anchor().is_none());
        }
        assert_ne!(t.policy, start, "trained");
        drift.push(compare_on_walk(&start, &t.policy, &eval));
    }
    let ((agree, kl), (plain_agree, plain_kl)) = (drift[0], drift[1]);
    assert!(
        agree > 0.9 && kl < 0.3 && plain_kl > 5.0 * kl,
        "anchored: greedy agreement {agree}, KL {kl}; plain PPO: {plain_agree}, KL {plain_kl}"
    );
}

#[test]
fn anchoring_takes_the_updates_kickstarting_leaves_and_survives_a_resume() {
    let (m, p) = kickstarted(1.0, 1000, 8);
    let p = PpoConfig {
        anchor_weight: 0.5,
        ..p
    };
    let (vary, p, mut t) = kept_to_three_uavs(&m, p);
    let (mut kicked, mut kept) = (0, 0);
    let dir = std::env::temp_dir().join(format!("argus-anchor-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("checkpoint.safetensors");
    for k in 0..p.episodes {
        if k == 4 {
            t.save(&path).unwrap();
            let anchor = t.anchor().cloned();
            assert!(anchor.is_some(), "set by the first update");
            t = Trainer::resume(&path, None).unwrap();
            t.set_teacher(Box::new(stay));
            assert_eq!(
                t.anchor().cloned(),
                anchor,
                "the checkpoint carries the anchor"
            );
        }
        let uavs = scenarios::draw(&m, &vary, p.seed, k).uavs;
        let s = t.update();
        if uavs >= 3 {
            assert_eq!(s.teacher_weight, p.teacher_weight_at(k), "{uavs} UAVs");
            assert_eq!((s.anchor_weight, s.anchor_kl), (0.0, 0.0));
            kicked += 1;
        } else {
            assert_eq!((s.teacher_weight, s.teacher_cross_entropy), (0.0, 0.0));
            assert_eq!(s.anchor_weight, 0.5, "{uavs} UAVs");
            assert!(s.anchor_kl > 0.0, "{uavs} UAVs");
            kept += 1;
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
    assert!(
        kicked > 0 && kept > 0,
        "{kicked} kickstarted, {kept} anchored"
    );
}

#[test]
fn a_bad_anchoring_weight_names_its_field() {
    for weight in [-0.5, f64::INFINITY, f64::NAN] {
        let (m, p) = anchored(weight, 3);
        let e = Trainer::new(m, p).err().expect("refused");
        assert!(e.to_string().contains("`anchor_weight`"), "{e}");
    }
}
