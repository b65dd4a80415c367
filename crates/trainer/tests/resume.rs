//! The same seed gives the same training run, and a resumed run continues exactly.

use argus_core::MissionConfig;
use argus_trainer::{PpoConfig, Trainer, Varied};

mod common;
use common::small;

#[test]
fn the_same_seed_gives_the_same_run() {
    let (m, p) = small();
    let mut a = Trainer::new(m.clone(), p.clone()).unwrap();
    let mut b = Trainer::new(m, p.clone()).unwrap();
    for _ in 0..2 {
        let (sa, sb) = (a.update(), b.update());
        assert_eq!(sa.returns, sb.returns);
        assert_eq!(sa.policy_loss, sb.policy_loss);
        assert_eq!(sa.value_loss, sb.value_loss);
    }
    assert_eq!(a.policy, b.policy);
    assert_eq!(a.value, b.value);
    let (m, _) = small();
    let mut c = Trainer::new(m, PpoConfig { seed: 10, ..p }).unwrap();
    c.update();
    assert_ne!(a.policy, c.policy, "another trainer seed must differ");
}

#[test]
fn training_moves_the_weights() {
    let (m, p) = small();
    let mut t = Trainer::new(m, p).unwrap();
    let (p0, v0) = (t.policy.clone(), t.value.clone());
    let s = t.update();
    assert_ne!(t.policy, p0);
    assert_ne!(t.value, v0);
    assert!(s.value_loss.is_finite() && s.value_loss > 0.0);
    assert!(
        s.entropy > 2.0 && s.entropy <= (9f64).ln() + 1e-6,
        "{}",
        s.entropy
    );
}

#[test]
fn a_resumed_run_continues_exactly() {
    let (m, p) = small();
    let dir = std::env::temp_dir().join(format!("argus-resume-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("ck.safetensors");
    let mut straight = Trainer::new(m.clone(), p.clone()).unwrap();
    let mut first = Trainer::new(m, p).unwrap();
    for _ in 0..2 {
        straight.update();
        first.update();
    }
    first.save(&path).unwrap();
    drop(first);
    let mut resumed = Trainer::resume(&path, None).unwrap();
    assert_eq!(resumed.episodes_done(), 2);
    let a = straight.update();
    let b = resumed.update();
    assert_eq!(a.returns, b.returns);
    assert_eq!(a.policy_loss, b.policy_loss);
    assert_eq!(straight.policy, resumed.policy);
    assert_eq!(straight.value, resumed.value);
    assert!(resumed.is_done());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_settings_name_their_field() {
    let (m, p) = small();
    let e = Trainer::new(
        m.clone(),
        PpoConfig {
            clip: 0.0,
            ..p.clone()
        },
    )
    .err()
    .unwrap();
    assert!(e.to_string().contains("`clip`"), "{e}");
    let e = Trainer::new(MissionConfig { crop: 11, ..m }, p)
        .err()
        .unwrap();
    assert!(e.to_string().contains("crop"), "{e}");
}

#[test]
fn a_run_across_ranges_draws_per_update_and_resumes_exactly() {
    let (m, p) = small();
    let p = PpoConfig { episodes: 8, ..p };
    let vary: Vec<Varied> = ["7=2..4", "8=10..20", "9=12..18", "10=0..5"]
        .iter()
        .map(|t| Varied::parse(t).unwrap())
        .collect();
    let dir = std::env::temp_dir().join(format!("argus-resume-ranges-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("ck.safetensors");
    let mut straight = Trainer::with_ranges(m.clone(), vary.clone(), p.clone()).unwrap();
    let mut first = Trainer::with_ranges(m.clone(), vary, p).unwrap();
    let mut missions = Vec::new();
    for _ in 0..5 {
        missions.push(straight.update().mission);
        first.update();
    }
    assert!(
        missions.iter().all(|c| c
            != &MissionConfig {
                seed: c.seed,
                ..m.clone()
            }),
        "the updates play drawn missions: {missions:?}"
    );
    for (k, c) in missions.iter().enumerate() {
        assert_eq!(c.seed, m.seed + k as u64, "episode k plays seed + k");
    }
    first.save(&path).unwrap();
    drop(first);
    let mut resumed = Trainer::resume(&path, None).unwrap();
    let (a, b) = (straight.update(), resumed.update());
    assert_eq!(a.mission, b.mission);
    assert_eq!(a.returns, b.returns);
    assert_eq!(straight.policy, resumed.policy);
    assert_eq!(straight.value, resumed.value);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_range_that_gives_invalid_missions_is_refused() {
    let (m, p) = small();
    let v = Varied {
        figure: "9".into(),
        lo: 12,
        hi: 100_000,
    };
    let e = Trainer::with_ranges(m, vec![v], p)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("--vary 9=12..100000"), "{e}");
}

#[test]
fn a_warm_start_takes_the_nets_and_nothing_else() {
    let (m, p) = small();
    let mut a = Trainer::new(m.clone(), p.clone()).unwrap();
    a.update();
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("warm_start");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("checkpoint.safetensors");
    a.save(&path).unwrap();
    let other = PpoConfig {
        seed: 11,
        lr_policy: 1e-4,
        ..p
    };
    let mut b = Trainer::new(m, other.clone()).unwrap();
    assert_ne!(b.policy, a.policy);
    b.start_from(&path).unwrap();
    assert_eq!(b.policy, a.policy);
    assert_eq!(b.value, a.value);
    assert_eq!(b.episodes_done(), 0);
    assert_eq!(b.ppo, other, "the settings are the new run's");
    let before = b.policy.clone();
    b.update();
    assert_ne!(b.policy, before);
    let missing = b.start_from(&dir.join("none.safetensors")).unwrap_err();
    assert!(
        missing.to_string().contains("none.safetensors"),
        "{missing}"
    );
    // Nets trained on crops of another reach are refused: their pixels mean other cells.
    let wide = argus_core::MissionConfig {
        view_reach: 20,
        ..b.mission.clone()
    };
    let mut c = Trainer::new(wide, other).unwrap();
    let before = c.policy.clone();
    let e = c.start_from(&path).unwrap_err().to_string();
    assert!(e.contains("view_reach = 10"), "{e}");
    let e = c
        .start_policy_from(a.policy.clone(), 10, &path)
        .unwrap_err()
        .to_string();
    assert!(e.contains("view_reach = 10"), "{e}");
    assert_eq!(c.policy, before, "nothing taken");
    c.start_policy_from(a.policy.clone(), 20, &path).unwrap();
    assert_eq!(c.policy, a.policy);
}
