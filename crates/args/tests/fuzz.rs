//! Fuzzing of the scenario parser (a proptest harness; the wire decoders' is in
//! `crates/runtime/tests/fuzz.rs`): arbitrary text, edits of `scenarios/default.toml` and
//! arbitrary `--set` overrides. Nothing may panic; whatever is accepted is a valid
//! configuration, and one small enough is simulated for a few steps without a panic.
//!
//! CI runs a fixed seed and a bounded number of cases; for a longer run with fresh cases:
//! `PROPTEST_RNG_SEED=$RANDOM PROPTEST_CASES=100000 cargo test --release -p argus_args --test fuzz`.

use argus_args::ScenarioArgs;
use argus_core::{Action, Mission};
use proptest::prelude::*;
use proptest::test_runner::{Config, FileFailurePersistence, RngSeed};
use std::path::PathBuf;

fn config() -> Config {
    let mut c = Config::default();
    if std::env::var_os("PROPTEST_RNG_SEED").is_none() {
        c.rng_seed = RngSeed::Fixed(2026);
    }
    if std::env::var_os("PROPTEST_CASES").is_none() {
        c.cases = 1500;
    }
    c.failure_persistence = Some(Box::new(FileFailurePersistence::Direct(
        "proptest-regressions/fuzz.txt",
    )));
    c
}

const DEFAULT: &str = include_str!("../../../scenarios/default.toml");

/// Values a key may be set to: numbers at and beyond every bound, odd floats, strings.
fn values() -> impl Strategy<Value = String> {
    prop_oneof![
        any::<i64>().prop_map(|v| v.to_string()),
        any::<u64>().prop_map(|v| v.to_string()),
        any::<f64>().prop_map(|v| format!("{v:?}")),
        prop_oneof![
            Just("0"),
            Just("1"),
            Just("-1"),
            Just("4096"),
            Just("4097"),
            Just("65534"),
            Just("65535"),
            Just("1024"),
            Just("1e308"),
            Just("nan"),
            Just("inf"),
            Just("-0.0"),
            Just("0.999999"),
            Just("\"disc\""),
            Just("\"square\""),
            Just("true"),
            Just("[]"),
            Just("{}"),
            Just("\"\""),
        ]
        .prop_map(str::to_owned),
        "[a-z_\\.\"\\[\\]{}=0-9 -]{0,12}",
    ]
}

fn keys() -> impl Strategy<Value = String> {
    prop_oneof![
        prop_oneof![
            Just("grid_length"),
            Just("grid_width"),
            Just("uavs"),
            Just("targets"),
            Just("steps"),
            Just("sensing_range"),
            Just("comm_range"),
            Just("uav_decay"),
            Just("target_decay"),
            Just("crop"),
            Just("target_speed_max"),
            Just("turn_probability"),
            Just("fov"),
            Just("target_motion"),
            Just("seed"),
            Just("reward.local_tracking"),
            Just("reward"),
            Just("reward.x.y"),
        ]
        .prop_map(str::to_owned),
        "[a-z_\\.]{0,10}",
    ]
}

fn scenario_file(text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("argus-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{:?}.toml", std::thread::current().id()).replace(['(', ')'], ""));
    std::fs::write(&path, text).unwrap();
    path
}

/// Loads and, when accepted and small, simulates a few steps.
fn check(args: &ScenarioArgs) -> Result<(), TestCaseError> {
    if let Ok(cfg) = args.load() {
        prop_assert!(cfg.validate().is_ok(), "accepted but invalid: {cfg:?}");
        if cfg.memory_estimate() < 16 << 20
            && cfg.uavs <= 64
            && cfg.grid_length * cfg.grid_width <= 1 << 16
        {
            let mut m = Mission::new(cfg.clone()).expect("a valid configuration builds");
            let actions = vec![Action::from_index(1).unwrap(); cfg.uavs as usize];
            for _ in 0..cfg.steps.min(3) {
                m.step(&actions);
            }
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn arbitrary_scenario_text_never_panics(text in "(?s).{0,400}") {
        let args = ScenarioArgs { scenario: Some(scenario_file(&text)), ..Default::default() };
        check(&args)?;
    }

    #[test]
    fn edited_default_scenarios_never_panic(key in keys(), value in values(), drop_line in any::<usize>()) {
        // The default with one line dropped and one key appended (a later key of the same
        // name is a TOML error, which must be reported too).
        let lines: Vec<&str> = DEFAULT.lines().collect();
        let skip = drop_line % lines.len();
        let mut text: String = lines.iter().enumerate().filter(|&(i, _)| i != skip)
            .map(|(_, l)| format!("{l}\n")).collect();
        text = format!("{key} = {value}\n{text}");
        let args = ScenarioArgs { scenario: Some(scenario_file(&text)), ..Default::default() };
        check(&args)?;
    }

    #[test]
    fn arbitrary_overrides_never_panic(sets in prop::collection::vec((keys(), values()), 0..4)) {
        let args = ScenarioArgs {
            set: sets.iter().map(|(k, v)| format!("{k}={v}")).collect(),
            ..Default::default()
        };
        check(&args)?;
    }
}
