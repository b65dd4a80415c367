//! Nets wider or narrower than the paper's (`--conv-channels`, `--hidden`): they train, the
//! widths travel with checkpoints, and a warm start must match them.

use argus_nn::{Net, Widths, ACTIONS};
use argus_trainer::{checkpoint::checkpoint_widths, PpoConfig, Trainer};
use rand::SeedableRng;

mod common;
use common::small;

fn other() -> Widths {
    Widths::new(6, 48).unwrap()
}

#[test]
fn a_net_of_other_widths_trains_and_resumes_exactly() {
    let (m, p) = small();
    let ppo = PpoConfig {
        widths: other(),
        ..p
    };
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("widths");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("checkpoint.safetensors");
    let mut straight = Trainer::new(m.clone(), ppo.clone()).unwrap();
    assert_eq!(straight.policy.widths, other());
    assert_eq!(straight.value.widths, other());
    assert_eq!(straight.policy.fc1_w.len(), 48 * 6 * 20 * 20);
    let mut first = Trainer::new(m, ppo).unwrap();
    let before = straight.policy.clone();
    let a = straight.update();
    assert!(a.value_loss.is_finite());
    assert_ne!(straight.policy, before, "the update moved the policy");
    first.update();
    first.save(&path).unwrap();
    assert_eq!(checkpoint_widths(&path).unwrap(), other());
    let mut resumed = Trainer::resume(&path, None).unwrap();
    assert_eq!(resumed.ppo.widths, other());
    let (a, b) = (straight.update(), resumed.update());
    assert_eq!(a.returns, b.returns);
    assert_eq!(straight.policy, resumed.policy);
    assert_eq!(straight.value, resumed.value);
}

#[test]
fn a_warm_start_of_other_widths_is_refused_naming_the_flags() {
    let (m, p) = small();
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("widths_refused");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("checkpoint.safetensors");
    let wide = PpoConfig {
        widths: other(),
        ..p.clone()
    };
    Trainer::new(m.clone(), wide.clone())
        .unwrap()
        .save(&path)
        .unwrap();
    let mut paper = Trainer::new(m.clone(), p).unwrap();
    let before = (paper.policy.clone(), paper.value.clone());
    let e = paper.start_from(&path).unwrap_err().to_string();
    assert!(
        e.contains("--conv-channels 6 --hidden 48") && e.contains("4 conv channels, 200 hidden"),
        "{e}"
    );
    let net = Net::init(
        other(),
        ACTIONS,
        &mut rand_chacha::ChaCha8Rng::seed_from_u64(1),
    );
    let e = paper
        .start_policy_from(net.clone(), m.view_reach(), &path)
        .unwrap_err()
        .to_string();
    assert!(e.contains("--conv-channels 6 --hidden 48"), "{e}");
    assert_eq!((paper.policy, paper.value), before, "nothing taken");
    let mut same = Trainer::new(m.clone(), wide).unwrap();
    same.start_policy_from(net.clone(), m.view_reach(), &path)
        .unwrap();
    assert_eq!(same.policy, net);
}

#[test]
fn widths_out_of_range_are_refused_naming_the_field() {
    let (m, p) = small();
    for (widths, field) in [
        (
            Widths {
                conv_channels: 0,
                hidden: 200,
            },
            "conv_channels",
        ),
        (
            Widths {
                conv_channels: 4,
                hidden: 4096,
            },
            "hidden",
        ),
    ] {
        let ppo = PpoConfig {
            widths,
            ..p.clone()
        };
        let e = Trainer::new(m.clone(), ppo)
            .err()
            .expect("refused")
            .to_string();
        assert!(
            e.contains(&format!("`{field}`")) && e.contains("must be in"),
            "{e}"
        );
    }
}
