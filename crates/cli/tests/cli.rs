//! End-to-end tests of the `argus` binary (debug build; few, short episodes).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn argus(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_argus"))
        .args(args)
        .output()
        .expect("run argus")
}

/// Splits a command line at whitespace.
fn words(s: &str) -> Vec<&str> {
    s.split_whitespace().collect()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Runs `argus train` with the words of `flags`, then `extra`, into `dir`; asserts success.
fn train_into(dir: &Path, flags: &str, extra: &[&str]) {
    let mut args = words(flags);
    args.extend_from_slice(extra);
    args.extend(["--out", dir.to_str().unwrap()]);
    let o = argus(&args);
    assert!(o.status.success(), "{}", stderr(&o));
}

/// Runs `argus eval` with `sets` and expects a failure whose message names `field`.
fn rejects(sets: &[&str], field: &str) {
    let mut args = vec!["eval", "--policy", "random", "--episodes", "1"];
    for s in sets {
        args.extend(["--set", s]);
    }
    let o = argus(&args);
    assert!(!o.status.success(), "{sets:?} accepted");
    let err = stderr(&o);
    assert!(
        err.contains(field),
        "{sets:?}: stderr does not name `{field}`: {err}"
    );
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn eval_json_reports_metrics() {
    let o = argus(&words(
        "eval --policy random --episodes 4 --seed 7 --json --set grid_length=20 \
         --set grid_width=20 --set steps=30 --set reward.local_tracking=0.5",
    ));
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON on stdout");
    assert_eq!(v["policy"], "random");
    assert_eq!(v["episodes"], 4);
    assert_eq!(v["seed"], 7);
    assert_eq!(v["config"]["grid_length"], 20);
    assert_eq!(v["config"]["reward"]["local_tracking"], 0.5);
    for m in ["eta", "sigma", "beta"] {
        let mean = v[m]["mean"].as_f64().unwrap();
        let se = v[m]["se"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&mean), "{m} = {mean}");
        assert!(se >= 0.0, "{m} se = {se}");
    }
}

#[test]
fn eval_rewards_reports_each_term_and_the_weighted_return() {
    let run = |w: &str| {
        let o = argus(&words(&format!(
            "eval --policy pamts --episodes 3 --seed 2 --json --rewards --set grid_length=20 \
             --set grid_width=20 --set steps=40 --set reward.local_tracking={w}"
        )));
        assert!(o.status.success(), "{}", stderr(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON on stdout");
        let r = |k: &str| v["returns"][k]["mean"].as_f64().unwrap();
        let terms = ["l_r1", "g_r1", "h_r1", "l_r2", "g_r2", "r3", "r4"].map(r);
        (terms, r("return"))
    };
    let (terms, ret) = run("0.6");
    // The default weights, r3 and r4 unweighted: the return is the terms' weighted sum.
    let weights = [0.6, 0.2, 0.2, 0.7, 0.3, 1.0, 1.0];
    let sum: f64 = terms.iter().zip(weights).map(|(t, w)| t * w).sum();
    assert!(
        (ret - sum).abs() < 1e-9,
        "return {ret}, weighted terms {sum}"
    );
    assert!(terms[0] > 0.0 && terms[0] <= 40.0, "l_r1 {}", terms[0]);
    assert!(terms[5] <= 0.0 && terms[6] <= 0.0);
    // A weight changes the return, not the terms.
    let (terms2, ret2) = run("1.6");
    assert_eq!(terms, terms2);
    assert!((ret2 - ret - terms[0]).abs() < 1e-9);
    // Without the flag there is no "returns".
    let o = argus(&words(
        "eval --policy random --episodes 1 --json --set steps=5",
    ));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v.get("returns").is_none());
}

#[test]
fn eval_table_and_default_scenario() {
    let scenario = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/default.toml");
    let o = argus(&[
        "eval",
        "--policy",
        "pamts",
        "--episodes",
        "2",
        "--scenario",
        scenario,
        "--set",
        "steps=10",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8(o.stdout).unwrap();
    for m in ["eta", "sigma", "beta"] {
        assert!(out.lines().any(|l| l.starts_with(m)), "{out}");
    }
}

#[test]
fn bad_values_name_their_field() {
    rejects(&["grid_length=0"], "grid_length");
    rejects(&["crop=20"], "crop");
    rejects(&["target_speed_max=1.0"], "target_speed_max");
    rejects(&["foo=1"], "unknown field `foo`");
    rejects(&["reward.bogus=1"], "unknown field `bogus`");
    rejects(&["steps=-3"], "steps");
    rejects(&["fov=hexagon"], "fov");
    rejects(&["reward.proximity=nan"], "reward.proximity");
    rejects(&["reward.tracking_credit=all"], "tracking_credit");
    rejects(
        &["grid_length=2", "grid_width=2", "sensing_range=1", "uavs=5"],
        "uavs",
    );
}

#[test]
fn bad_scenario_file_is_reported() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("bad_scenario");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bad.toml");
    std::fs::write(&path, "uavs = 3\nsensing_rnage = 4\n").unwrap();
    let o = argus(&[
        "eval",
        "--policy",
        "random",
        "--scenario",
        path.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(
        err.contains("sensing_rnage") && err.contains("bad.toml"),
        "{err}"
    );
    let o = argus(&words(
        "eval --policy random --scenario /nonexistent/x.toml",
    ));
    assert!(!o.status.success());
    assert!(stderr(&o).contains("/nonexistent/x.toml"));
}

#[test]
fn unknown_policy_is_rejected() {
    let o = argus(&["eval", "--policy", "teleport", "--episodes", "1"]);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(err.contains("unknown policy `teleport`"), "{err}");
    assert!(err.contains("onnx:PATH"), "{err}");
    let o = argus(&["sweep", "--figure", "10", "--policies", "random,teleport"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("unknown policy `teleport`"));
    let o = argus(&["sweep", "--figure", "6"]);
    assert!(!o.status.success());
}

#[test]
fn sweep_writes_csv_and_plots() {
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("sweep_fig10");
    let _ = std::fs::remove_dir_all(&out);
    let mut args =
        words("sweep --figure 10 --episodes 2 --policies random,a-cmommt --set steps=20");
    args.extend(["--out", out.to_str().unwrap()]);
    let o = argus(&args);
    let err = stderr(&o);
    assert!(
        o.status.success(),
        "sweep failed (plots need DejaVuSans.ttf from `fonts-dejavu-core`, or ARGUS_FONT): {err}"
    );
    let csv = std::fs::read_to_string(out.join("fig10.csv")).expect("fig10.csv");
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "figure,parameter,value,policy,episodes,eta,eta_se,sigma,sigma_se,beta,beta_se"
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 10, "{csv}");
    let mut seen = Vec::new();
    for r in &rows {
        assert_eq!(r.len(), 11);
        assert_eq!((r[0], r[1], r[4]), ("10", "comm_range", "2"));
        for x in &r[5..] {
            let x: f64 = x.parse().unwrap();
            assert!((0.0..=1.0).contains(&x), "{csv}");
        }
        seen.push((r[3], r[2]));
    }
    for p in ["random", "a-cmommt"] {
        for v in ["0", "5", "10", "15", "20"] {
            assert!(seen.contains(&(p, v)), "missing {p} at {v}: {csv}");
        }
    }
    for m in ["eta", "sigma", "beta"] {
        let png = std::fs::read(out.join(format!("fig10_{m}.png"))).expect("png written");
        assert!(png.starts_with(b"\x89PNG"), "fig10_{m}.png is not a PNG");
    }
    let md = std::fs::read_to_string(out.join("fig10.md")).expect("fig10.md");
    assert!(md.contains("eta | comm_range = 0 |"), "{md}");
    // 3 tables x (header + rule + 2 policies).
    assert_eq!(md.lines().filter(|l| l.contains('|')).count(), 12, "{md}");
}

#[test]
fn missing_font_is_a_clear_error() {
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("sweep_nofont");
    let o = Command::new(env!("CARGO_BIN_EXE_argus"))
        .args([
            "sweep",
            "--figure",
            "7",
            "--episodes",
            "1",
            "--out",
            out.to_str().unwrap(),
        ])
        .env("ARGUS_FONT", "/nonexistent/font.ttf")
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(
        err.contains("fonts-dejavu-core") && err.contains("ARGUS_FONT"),
        "{err}"
    );
}

#[test]
fn sweep_refuses_to_override_the_swept_parameter() {
    let out = Command::new(env!("CARGO_BIN_EXE_argus"))
        .args([
            "sweep",
            "--figure",
            "9",
            "--episodes",
            "1",
            "--set",
            "grid_width=30",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("grid_width") && err.contains("Fig. 9"),
        "{err}"
    );
}

/// A random-weight policy network exported to ONNX (needs `.venv` from scripts/setup.sh).
fn random_onnx_policy(name: &str) -> PathBuf {
    use rand::SeedableRng;
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("onnx_policy");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    let net = argus_nn::Net::init(
        argus_nn::Widths::PAPER,
        9,
        &mut rand_chacha::ChaCha8Rng::seed_from_u64(0),
    );
    argus_onnx::write_policy(&net, &path, &[]).unwrap();
    path
}

#[test]
fn eval_runs_an_onnx_policy() {
    let path = random_onnx_policy("eval.onnx");
    let spec = format!("onnx:{}", path.display());
    for exec in ["sample", "greedy"] {
        let mut args = vec!["eval", "--policy", &spec, "--exec", exec];
        args.extend(words("--episodes 2 --json --set steps=20"));
        let o = argus(&args);
        assert!(
            o.status.success(),
            "{} (the ONNX Runtime library comes from scripts/setup.sh)",
            stderr(&o)
        );
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON on stdout");
        assert_eq!(v["policy"], spec.as_str());
        assert_eq!(v["exec"], exec);
        assert_eq!(v["episodes"], 2);
        for m in ["eta", "sigma", "beta"] {
            let mean = v[m]["mean"].as_f64().unwrap();
            assert!((0.0..=1.0).contains(&mean), "{m} = {mean}");
        }
    }

    let o = argus(&["eval", "--policy", &spec, "--set", "crop=11"]);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(err.contains("crop") && err.contains("21"), "{err}");
    assert!(!err.contains("panicked"), "{err}");

    let o = argus(&["eval", "--policy", "onnx:/nonexistent/p.onnx"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("/nonexistent/p.onnx"), "{}", stderr(&o));
}

#[test]
fn sweep_accepts_onnx_policies() {
    let path = random_onnx_policy("sweep.onnx");
    let spec = format!("onnx:{}", path.display());
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("sweep_fig10_onnx");
    let _ = std::fs::remove_dir_all(&out);
    let policies = format!("random,{spec}");
    let mut args = vec!["sweep", "--figure", "10", "--policies", &policies];
    args.extend(words("--episodes 1 --exec greedy --set steps=10"));
    args.extend(["--out", out.to_str().unwrap()]);
    let o = argus(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(out.join("fig10.csv")).expect("fig10.csv");
    let onnx_rows = csv.lines().filter(|l| l.contains(&spec)).count();
    assert_eq!(onnx_rows, 5, "{csv}");
}

#[test]
fn the_shipped_policy_loads_and_runs() {
    let model = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/policy.onnx");
    let out = Command::new(env!("CARGO_BIN_EXE_argus"))
        .args([
            "eval",
            "--policy",
            &format!("onnx:{model}"),
            "--episodes",
            "2",
            "--json",
        ])
        .args(["--set", "steps=30"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let eta = v["eta"]["mean"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&eta), "{v}");
}

#[test]
fn render_writes_an_animated_gif_and_png_frames() {
    let out = std::env::temp_dir().join(format!("argus-render-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let o = argus(&[
        "render",
        "--policy",
        "pamts",
        "--set",
        "steps=12",
        "--set",
        "grid_length=20",
        "--set",
        "grid_width=16",
        "--every",
        "2",
        "--png-every",
        "5",
        "--cell-px",
        "6",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    // Steps 0, 2, ..., 12 in the GIF; 0, 5, 10 and the last step as PNGs.
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::RGBA);
    let mut d = opts
        .read_info(std::fs::File::open(out.join("episode.gif")).unwrap())
        .unwrap();
    assert_eq!((d.width(), d.height()), (20 * 6, 16 * 6 + 24));
    let mut frames = 0;
    while d.read_next_frame().unwrap().is_some() {
        frames += 1;
    }
    assert_eq!(frames, 7);
    for s in [0, 5, 10, 12] {
        let png = out.join(format!("frame_{s:04}.png"));
        let bytes = std::fs::read(&png).unwrap_or_else(|_| panic!("{} missing", png.display()));
        assert_eq!(&bytes[1..4], b"PNG");
    }
    let bad = argus(&[
        "render",
        "--policy",
        "pamts",
        "--uav",
        "9",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!bad.status.success());
    assert!(stderr(&bad).contains("--uav = 9: must be below the mission's number of UAVs (5)"));
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn a_later_flag_overrides_an_earlier_one() {
    // scripts/evaluate.sh passes `--exec greedy` before the user's flags.
    let model = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/policy.onnx");
    let policy = format!("onnx:{model}");
    let o = argus(&[
        "eval",
        "--policy",
        &policy,
        "--episodes",
        "1",
        "--exec",
        "greedy",
        "--exec",
        "sample",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["exec"], "sample");
}

#[test]
fn train_and_export_refuse_to_overwrite_without_force() {
    let run = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("train_no_overwrite");
    let _ = std::fs::remove_dir_all(&run);
    let dir = run.to_str().unwrap();
    let train = |extra: &[&str]| {
        let mut args = words(
            "train --episodes 2 --log-every 1 --checkpoint-every 1 --set steps=10 --set uavs=2 \
             --eval-episodes 1 --validate-every 0",
        );
        args.extend(["--out", dir]);
        args.extend(extra);
        argus(&args)
    };
    let o = train(&[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(run.join("checkpoint-2.safetensors").exists());
    let o = train(&[]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("holds a run already") && stderr(&o).contains("--force"));
    // --force replaces the run whole: no checkpoint of the old one is left mixed in.
    std::fs::write(run.join("checkpoint-900.safetensors"), b"old").unwrap();
    let o = train(&["--force"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!run.join("checkpoint-900.safetensors").exists());
    // export writes into the run by default, and refuses to overwrite.
    let export = |extra: &[&str]| {
        let mut args = vec!["export", "--run", dir, "--eval-episodes", "1"];
        args.extend(extra);
        argus(&args)
    };
    let o = export(&[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(run.join("policy.onnx").exists() && run.join("policy.json").exists());
    let o = export(&[]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("exists: --force overwrites it"),
        "{}",
        stderr(&o)
    );
    let o = export(&["--force"]);
    assert!(o.status.success(), "{}", stderr(&o));
    std::fs::remove_dir_all(&run).unwrap();
}

#[test]
fn train_across_ranges_validates_every_sweep_point_and_keeps_the_best() {
    let run = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("train_validation");
    let _ = std::fs::remove_dir_all(&run);
    let dir = run.to_str().unwrap();
    let train = |extra: &str| {
        let mut args = words(
            "train --log-every 1 --checkpoint-every 1 --set steps=10 --set uavs=2 \
             --eval-episodes 1 --validate-every 1 --validation-episodes 1",
        );
        args.extend(["--out", dir]);
        args.extend(words(extra));
        argus(&args)
    };
    let o = train("--episodes 2 --vary 7=2..3 --vary 10=0..5");
    assert!(o.status.success(), "{}", stderr(&o));
    let rows = || {
        let text = std::fs::read_to_string(run.join("validation.csv")).unwrap();
        text.lines()
            .skip(1)
            .map(|l| l.split(',').map(str::to_owned).collect::<Vec<_>>())
            .collect::<Vec<_>>()
    };
    let count = |rows: &[Vec<String>], policy: &str, episodes: &str| {
        rows.iter()
            .filter(|r| r[3] == policy && r[0] == episodes)
            .count()
    };
    let r = rows();
    // 20 sweep points (Figs. 7-10): PAMTS and A-CMOMMT once, the policy at every validation.
    assert_eq!(count(&r, "pamts", "0"), 20);
    assert_eq!(count(&r, "a-cmommt", "0"), 20);
    assert_eq!(count(&r, "policy", "1"), 20);
    assert_eq!(count(&r, "policy", "2"), 20);
    assert!(run.join("validation.png").exists() && run.join("best.safetensors").exists());
    let best: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("best.json")).unwrap()).unwrap();
    assert!(
        [1, 2].contains(&best["episodes"].as_u64().unwrap()),
        "{best}"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["vary"][0]["figure"], "7");
    assert_eq!(report["vary"][1]["hi"], 5);
    // The ranges come from the checkpoint when resuming; a resumed run validates on.
    let o = train("--episodes 3 --resume --vary 7=2..3");
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("--vary comes from the checkpoint"),
        "{}",
        stderr(&o)
    );
    let o = train("--episodes 3 --resume");
    assert!(o.status.success(), "{}", stderr(&o));
    let r = rows();
    assert_eq!(count(&r, "policy", "2"), 20, "no row is repeated");
    assert_eq!(count(&r, "policy", "3"), 20);
    assert_eq!(count(&r, "pamts", "0"), 20);
    // select scores every checkpoint kept on the validation seeds and names the best.
    let o = argus(&["select", "--run", dir, "--episodes", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("chosen: "), "{out}");
    let scored = std::fs::read_to_string(run.join("select.csv")).unwrap();
    for name in [
        "best.safetensors",
        "checkpoint-3.safetensors",
        "checkpoint.safetensors",
    ] {
        assert!(scored.contains(name), "{scored}");
    }
    // Another block of validation seeds plays other episodes; seeds off the block are refused.
    let points = std::fs::read_to_string(run.join("select_points.csv")).unwrap();
    // Each checkpoint's points carry its name: checkpoint-3 and checkpoint share 3 episodes.
    for name in ["checkpoint-3.safetensors", "checkpoint.safetensors"] {
        let named = points.lines().filter(|l| l.split(',').nth(3) == Some(name));
        assert_eq!(named.count(), 20, "{name}: {points}");
    }
    let o = argus(&[
        "select",
        "--run",
        dir,
        "--episodes",
        "1",
        "--first-seed",
        "700000",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let other = std::fs::read_to_string(run.join("select_points.csv")).unwrap();
    assert_ne!(points, other, "the same episodes on other seeds");
    for seed in ["5", "999999"] {
        let o = argus(&[
            "select",
            "--run",
            dir,
            "--episodes",
            "2",
            "--first-seed",
            seed,
        ]);
        assert!(!o.status.success(), "--first-seed {seed} accepted");
        assert!(
            stderr(&o).contains(&format!("--first-seed {seed}")),
            "{}",
            stderr(&o)
        );
    }
    std::fs::remove_dir_all(&run).unwrap();
}

#[test]
fn train_names_a_bad_range() {
    for (vary, needle) in [
        ("7=0..5", "uavs = 0"),
        ("9=30..10", "lo 30 must be <= hi 10"),
        ("loss=0..80", "must be one of 7 (uavs)"),
        ("7:2..5", "KEY=LO..HI"),
    ] {
        let o = argus(&[
            "train",
            "--episodes",
            "1",
            "--vary",
            vary,
            "--out",
            "/nonexistent/x",
        ]);
        assert!(!o.status.success());
        assert!(stderr(&o).contains(needle), "{vary}: {}", stderr(&o));
    }
}

#[test]
fn train_imitates_a_baseline_before_ppo() {
    let run = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("train_imitation");
    let _ = std::fs::remove_dir_all(&run);
    let dir = run.to_str().unwrap();
    let train = |extra: &str| {
        let mut args = words(
            "train --episodes 1 --log-every 1 --checkpoint-every 1 --set steps=10 --set uavs=2 \
             --eval-episodes 1 --validate-every 1 --validation-episodes 1",
        );
        args.extend(["--out", dir]);
        args.extend(words(extra));
        argus(&args)
    };
    let o = train("--imitate a-cmommt --imitate-episodes 3 --imitate-envs 2");
    assert!(o.status.success(), "{}", stderr(&o));
    let log = std::fs::read_to_string(run.join("imitation.csv")).unwrap();
    let episodes: Vec<&str> = log
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(episodes, ["2", "3"], "{log}");
    assert!(run.join("imitation.safetensors").exists());
    let validation = std::fs::read_to_string(run.join("validation.csv")).unwrap();
    let after_imitation = validation
        .lines()
        .filter(|l| l.starts_with("0,") && l.contains(",policy,"))
        .count();
    assert_eq!(after_imitation, 20, "{validation}");
    let info: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("run.json")).unwrap()).unwrap();
    assert_eq!(info["imitation"]["teacher"], "a-cmommt");
    // The exported model's metadata names the warm start and has both decision rules' figures.
    let o = argus(&["export", "--run", dir, "--eval-episodes", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("policy.json")).unwrap()).unwrap();
    assert_eq!(meta["imitation"]["episodes"], 3);
    assert_eq!(meta["evaluation_greedy"]["exec"], "greedy");
    assert!(
        meta["evaluation_greedy"]["eta"]["mean"].is_number(),
        "{meta}"
    );
    for (extra, needle) in [
        ("--resume --imitate pamts", "fresh run only"),
        (
            "--force --imitate pamts --imitate-student-share 1.5",
            "student_share is 1.5, must be in [0, 1]",
        ),
        (
            "--force --imitate pamts --imitate-episodes 0",
            "episodes is 0, must be >= 1",
        ),
        ("--force --imitate nobody", "unknown policy `nobody`"),
    ] {
        let o = train(extra);
        assert!(!o.status.success(), "{extra} accepted");
        assert!(stderr(&o).contains(needle), "{extra}: {}", stderr(&o));
    }
    assert!(
        run.join("imitation.safetensors").exists(),
        "a refused run removes nothing"
    );
    std::fs::remove_dir_all(&run).unwrap();
}

#[test]
fn train_kickstarts_from_a_baseline_and_resumes_with_it() {
    let run = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("train_kickstart");
    let _ = std::fs::remove_dir_all(&run);
    let dir = run.to_str().unwrap();
    let train = |extra: &str| {
        let mut args = words(
            "train --log-every 1 --checkpoint-every 1 --set steps=10 --set uavs=2 \
             --eval-episodes 1 --validate-every 0",
        );
        args.extend(["--out", dir]);
        args.extend(words(extra));
        argus(&args)
    };
    let o = train("--episodes 2 --kickstart pamts --kickstart-weight 0.8 --kickstart-episodes 4");
    assert!(o.status.success(), "{}", stderr(&o));
    let column = |name: &str| -> Vec<f64> {
        let log = std::fs::read_to_string(run.join("log.csv")).unwrap();
        let mut lines = log.lines();
        let at = lines
            .next()
            .unwrap()
            .split(',')
            .position(|c| c == name)
            .unwrap_or_else(|| panic!("no {name} in {log}"));
        lines
            .map(|l| l.split(',').nth(at).unwrap().parse().unwrap())
            .collect()
    };
    let w = column("teacher_weight");
    assert!(
        (w[0] - 0.8).abs() < 1e-9 && (w[1] - 0.6).abs() < 1e-9,
        "{w:?}"
    );
    assert!(column("teacher_cross_entropy").iter().all(|&c| c > 0.0));
    // The teacher and its schedule come from the checkpoint.
    let o = train("--episodes 5 --resume");
    assert!(o.status.success(), "{}", stderr(&o));
    let w = column("teacher_weight");
    assert_eq!(w.len(), 5);
    assert!(
        (w[2] - 0.4).abs() < 1e-9 && (w[3] - 0.2).abs() < 1e-9 && w[4] == 0.0,
        "{w:?}"
    );
    // A warm start from that run's checkpoint, in a run of its own.
    let saved = run.with_file_name("train_kickstart_start.safetensors");
    std::fs::copy(run.join("checkpoint.safetensors"), &saved).unwrap();
    let init = format!("--episodes 1 --force --init {}", saved.display());
    let o = train(&init);
    assert!(o.status.success(), "{}", stderr(&o));
    let info: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("run.json")).unwrap()).unwrap();
    assert_eq!(info["init"], saved.to_str().unwrap());
    let o = argus(&["export", "--run", dir, "--eval-episodes", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("policy.json")).unwrap()).unwrap();
    assert_eq!(meta["init"], saved.to_str().unwrap(), "{meta}");
    // A warm start from the exported policy: the policy's weights, the value net fresh.
    let shipped = run.with_file_name("train_kickstart_policy.onnx");
    std::fs::copy(run.join("policy.onnx"), &shipped).unwrap();
    let from_onnx = format!(
        "--episodes 1 --force --epochs-policy 0 --init {}",
        shipped.display()
    );
    let o = train(&from_onnx);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = argus(&["export", "--run", dir, "--eval-episodes", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let tensors = |p: &Path| {
        let net = argus_onnx::read_policy(p).unwrap();
        net.tensors().map(<[f32]>::to_vec)
    };
    assert_eq!(tensors(&run.join("policy.onnx")), tensors(&shipped));
    // Anchoring to the policy a run starts from; the anchor comes from the checkpoint.
    let anchored = format!(
        "--episodes 2 --force --anchor-weight 0.5 --init {}",
        saved.display()
    );
    let o = train(&anchored);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = train("--episodes 3 --resume");
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(column("anchor_weight"), [0.5; 3]);
    let kl = column("anchor_kl");
    assert!(kl.iter().all(|&k| k >= 0.0) && kl[2] > 0.0, "{kl:?}");
    assert!(column("teacher_weight").iter().all(|&w| w == 0.0));
    let garbage = run.with_file_name("train_kickstart_garbage.onnx");
    std::fs::write(&garbage, b"not a model").unwrap();
    let garbage = format!("--episodes 1 --force --init {}", garbage.display());
    let resumed = format!("--episodes 2 --resume --init {}", saved.display());
    let inside = format!("--episodes 1 --force --init {dir}/checkpoint.safetensors");
    let other_critic = format!(
        "--episodes 1 --force --critic team --init {}",
        saved.display()
    );
    let other_value_norm = format!(
        "--episodes 1 --force --value-norm --init {}",
        saved.display()
    );
    for (extra, needle) in [
        (resumed.as_str(), "leave out --resume"),
        (inside.as_str(), "outside --out"),
        (garbage.as_str(), "not an ONNX model"),
        (
            "--episodes 6 --resume --kickstart pamts",
            "comes from the checkpoint",
        ),
        (
            "--episodes 2 --force --kickstart pamts --kickstart-weight=-1",
            "`teacher_weight` = -1",
        ),
        (
            "--episodes 2 --force --kickstart pamts --kickstart-episodes 0",
            "`teacher_episodes` = 0",
        ),
        (
            "--episodes 6 --resume --kickstart-scope 10=15..20",
            "--kickstart-scope come from the checkpoint",
        ),
        (
            "--episodes 2 --force --kickstart pamts --kickstart-scope 10=20..15",
            "invalid --kickstart-scope `10=20..15`: lo 20 must be <= hi 15",
        ),
        (
            "--episodes 2 --force --kickstart pamts --kickstart-scope loss=0..80",
            "must be one of 7 (uavs)",
        ),
        (
            "--episodes 2 --force --kickstart-scope 7=12..20",
            "`teacher_scope` = 7=12..20",
        ),
        (
            "--episodes 6 --resume --critic team",
            "--critic comes from the checkpoint",
        ),
        (other_critic.as_str(), "pass --critic own"),
        (
            "--episodes 6 --resume --value-norm",
            "--value-norm comes from the checkpoint",
        ),
        (other_value_norm.as_str(), "leave out --value-norm"),
        (
            "--episodes 6 --resume --anchor-weight 1",
            "--anchor-weight comes from the checkpoint",
        ),
        (
            "--episodes 1 --force --anchor-weight=-1",
            "`anchor_weight` = -1",
        ),
        ("--episodes 1 --force --critic bogus", "`own` or `team`"),
    ] {
        let o = train(extra);
        assert!(!o.status.success(), "{extra} accepted");
        assert!(stderr(&o).contains(needle), "{extra}: {}", stderr(&o));
        if extra == garbage || extra == other_critic || extra == other_value_norm {
            assert!(
                run.join("run.json").is_file(),
                "--force kept the run it refused to replace"
            );
        }
    }
    // The team critic trains, and the run says so.
    let o = train("--episodes 1 --force --critic team");
    assert!(o.status.success(), "{}", stderr(&o));
    let info: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("run.json")).unwrap()).unwrap();
    assert_eq!(info["ppo"]["critic"], "team", "{info}");
    // Nets of other widths train, export and warm-start a run of their widths.
    let o = train("--episodes 1 --force --conv-channels 6 --hidden 48");
    assert!(o.status.success(), "{}", stderr(&o));
    let info: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("run.json")).unwrap()).unwrap();
    assert_eq!(info["ppo"]["widths"]["conv_channels"], 6, "{info}");
    assert_eq!(info["ppo"]["widths"]["hidden"], 48, "{info}");
    let o = argus(&["export", "--run", dir, "--eval-episodes", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let narrow = run.with_file_name("train_kickstart_narrow.onnx");
    std::fs::copy(run.join("policy.onnx"), &narrow).unwrap();
    let read = argus_onnx::read_policy(&narrow).unwrap();
    assert_eq!((read.widths.conv_channels, read.widths.hidden), (6, 48));
    // The metadata names them too (protobuf stores the strings as they are).
    let bytes = std::fs::read(&narrow).unwrap();
    for text in ["argus.widths", r#"{"conv_channels":6,"hidden":48}"#] {
        assert!(
            bytes.windows(text.len()).any(|w| w == text.as_bytes()),
            "no {text} in the model"
        );
    }
    // Without width flags the warm start's widths are taken; with others it is refused.
    let from_narrow = format!("--episodes 1 --force --init {}", narrow.display());
    let o = train(&from_narrow);
    assert!(o.status.success(), "{}", stderr(&o));
    let info: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("run.json")).unwrap()).unwrap();
    assert_eq!(info["ppo"]["widths"]["hidden"], 48, "{info}");
    let to_paper = format!("{from_narrow} --hidden 200 --conv-channels 4");
    for (extra, needle) in [
        (to_paper.as_str(), "pass --conv-channels 6 --hidden 48"),
        (
            "--episodes 3 --resume --hidden 64",
            "come from the checkpoint when resuming",
        ),
        (
            "--episodes 1 --force --hidden 0",
            "`hidden` = 0: must be in 1..=2048",
        ),
        (
            "--episodes 1 --force --conv-channels 65",
            "`conv_channels` = 65: must be in 1..=64",
        ),
    ] {
        let o = train(extra);
        assert!(!o.status.success(), "{extra} accepted");
        assert!(stderr(&o).contains(needle), "{extra}: {}", stderr(&o));
    }
    std::fs::remove_dir_all(&run).unwrap();
}

#[test]
fn average_writes_a_checkpoint_of_the_mean_weights_of_one_run() {
    let base = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("average");
    let _ = std::fs::remove_dir_all(&base);
    let train = |name: &str, uavs: &str, seed: &str| {
        let dir = base.join(name);
        let set = format!("uavs={uavs}");
        train_into(
            &dir,
            "train --episodes 2 --log-every 1 --checkpoint-every 1 --keep-every 1 --set steps=10 \
             --eval-episodes 1 --validate-every 0",
            &["--set", &set, "--train-seed", seed],
        );
        dir
    };
    let (a, b) = (train("a", "2", "0"), train("b", "3", "0"));
    // `c` differs from `a` in its training seed only: a soup needs --across-seeds.
    let c = train("c", "2", "9");
    let ck = |dir: &PathBuf, n: u32| {
        dir.join(format!("checkpoint-{n}.safetensors"))
            .to_str()
            .unwrap()
            .to_owned()
    };
    let out = a.join("mean.safetensors");
    let average = |list: String| {
        argus(&[
            "average",
            "--checkpoints",
            &list,
            "--out",
            out.to_str().unwrap(),
        ])
    };
    let o = average(format!("{},{}", ck(&a, 1), ck(&a, 2)));
    assert!(o.status.success(), "{}", stderr(&o));
    let o = argus(&[
        "export",
        "--run",
        a.to_str().unwrap(),
        "--checkpoint",
        out.to_str().unwrap(),
        "--eval-episodes",
        "1",
    ]);
    assert!(o.status.success(), "the average exports: {}", stderr(&o));
    // A resumed run whose schedule was extended is still one run.
    let o = argus(&[
        "train",
        "--out",
        a.to_str().unwrap(),
        "--resume",
        "--episodes",
        "3",
        "--eval-episodes",
        "1",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = argus(&[
        "average",
        "--checkpoints",
        &format!("{},{}", ck(&a, 1), ck(&a, 3)),
        "--out",
        a.join("mean-1-3.safetensors").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let soup = a.join("soup.safetensors");
    let soup_of = |extra: &[&str]| {
        let list = format!("{},{}", ck(&a, 2), ck(&c, 2));
        let mut args = vec![
            "average",
            "--checkpoints",
            &list,
            "--out",
            soup.to_str().unwrap(),
        ];
        args.extend(extra);
        argus(&args)
    };
    let o = soup_of(&[]);
    assert!(
        !o.status.success(),
        "two seeds averaged without --across-seeds"
    );
    assert!(
        stderr(&o).contains("only the training seed differs: --across-seeds averages them"),
        "{}",
        stderr(&o)
    );
    let o = soup_of(&["--across-seeds"]);
    assert!(o.status.success(), "{}", stderr(&o));
    // The soup's weights are the mean of the two runs' weights, tensor by tensor.
    let nets = |p: &str| {
        let t = argus_trainer::Trainer::resume(std::path::Path::new(p), None).unwrap();
        (t.policy, t.value)
    };
    let (pa, va) = nets(&ck(&a, 2));
    let (pc, vc) = nets(&ck(&c, 2));
    let (ps, vs) = nets(soup.to_str().unwrap());
    for ((x, y), s) in [(&pa, &pc, &ps), (&va, &vc, &vs)]
        .iter()
        .flat_map(|(x, y, s)| x.tensors().into_iter().zip(y.tensors()).zip(s.tensors()))
    {
        assert_ne!(x, y, "the two seeds trained the same weights");
        for ((s, x), y) in s.iter().zip(x).zip(y) {
            assert!((s - (x + y) / 2.0).abs() <= 1e-6 * (1.0 + x.abs() + y.abs()));
        }
    }
    // Other settings still refuse, with or without the flag.
    let o = argus(&[
        "average",
        "--checkpoints",
        &format!("{},{}", ck(&a, 1), ck(&b, 2)),
        "--out",
        soup.to_str().unwrap(),
        "--force",
        "--across-seeds",
    ]);
    assert!(!o.status.success(), "runs of other missions averaged");
    assert!(stderr(&o).contains("is from another run"), "{}", stderr(&o));
    for (list, needle) in [
        (format!("{},{}", ck(&a, 1), ck(&a, 2)), "exists: --force"),
        (ck(&a, 1), "needs at least 2"),
        (
            format!("{},{}", ck(&a, 1), ck(&b, 2)),
            "is from another run",
        ),
    ] {
        let o = average(list.clone());
        assert!(!o.status.success(), "{list} accepted");
        assert!(stderr(&o).contains(needle), "{list}: {}", stderr(&o));
    }
    std::fs::remove_dir_all(&base).unwrap();
}

#[test]
fn average_moves_a_fine_tune_towards_the_anchor_it_carries() {
    let base = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("average_anchor");
    let _ = std::fs::remove_dir_all(&base);
    let train = |name: &str, seed: &str, anchor: &str| {
        let dir = base.join(name);
        train_into(
            &dir,
            "train --episodes 2 --log-every 2 --checkpoint-every 2 --set steps=10 --set uavs=2 \
             --eval-episodes 1 --validate-every 0",
            &["--anchor-weight", anchor, "--train-seed", seed],
        );
        dir.join("checkpoint.safetensors")
            .to_str()
            .unwrap()
            .to_owned()
    };
    let (a, b, plain) = (
        train("a", "0", "1"),
        train("b", "9", "1"),
        train("c", "0", "0"),
    );
    let out = base.join("wise.safetensors");
    let average = |list: &str, share: &str| {
        argus(&[
            "average",
            "--checkpoints",
            list,
            "--anchor-share",
            share,
            "--across-seeds",
            "--force",
            "--out",
            out.to_str().unwrap(),
        ])
    };
    let o = average(&a, "0.25");
    assert!(o.status.success(), "{}", stderr(&o));
    let t = |p: &str| argus_trainer::Trainer::resume(std::path::Path::new(p), None).unwrap();
    let (tuned, moved) = (t(&a), t(out.to_str().unwrap()));
    let anchor = tuned.anchor().expect("an anchored run carries its anchor");
    assert_eq!(
        moved.value, tuned.value,
        "the value net is the checkpoints' mean"
    );
    for ((m, x), q) in moved
        .policy
        .tensors()
        .into_iter()
        .zip(tuned.policy.tensors())
        .zip(anchor.tensors())
    {
        assert_ne!(x, q, "the fine-tune moved from its anchor");
        for ((m, x), q) in m.iter().zip(x).zip(q) {
            assert!((m - (0.75 * x + 0.25 * q)).abs() <= 1e-6 * (1.0 + x.abs() + q.abs()));
        }
    }
    for (list, share, needle) in [
        (a.clone(), "1", "--anchor-share 1: must be in [0, 1)"),
        (a.clone(), "1.5", "--anchor-share 1.5: must be in [0, 1)"),
        (a.clone(), "0", "needs at least 2 (1 with --anchor-share)"),
        (plain.clone(), "0.5", "carries no anchor"),
        (format!("{a},{b}"), "0.5", "carries another anchor"),
    ] {
        let o = average(&list, share);
        assert!(!o.status.success(), "{list} at {share} accepted");
        assert!(stderr(&o).contains(needle), "{list}: {}", stderr(&o));
    }
    std::fs::remove_dir_all(&base).unwrap();
}
#[test]
fn compare_counts_the_points_where_the_policy_beats_the_best_baseline() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("compare");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("fig7")).unwrap();
    let mut csv = String::from(
        "figure,parameter,value,policy,episodes,eta,eta_se,sigma,sigma_se,beta,beta_se\n",
    );
    for (i, v) in [2, 5, 10, 15, 20].iter().enumerate() {
        // The policy leads on every metric at the first two points; at M = 10 its eta trails
        // PAMTS by 0.03; beyond, its sigma is above A-CMOMMT's.
        let (eta, sigma) = match i {
            0 | 1 => (0.60, 0.10),
            2 => (0.47, 0.10),
            _ => (0.60, 0.25),
        };
        csv += &format!("7,uavs,{v},learned,50,{eta},0.01,{sigma},0.01,0.9,0.01\n");
        csv += &format!("7,uavs,{v},pamts,50,0.50,0.01,0.30,0.01,0.5,0.01\n");
        csv += &format!("7,uavs,{v},a-cmommt,50,0.45,0.01,0.20,0.01,0.6,0.01\n");
    }
    std::fs::write(dir.join("fig7/fig7.csv"), csv).unwrap();
    let results = dir.to_str().unwrap();
    let compare = |figure: &str, policy: &str| {
        argus(&[
            "compare",
            "--results",
            results,
            "--figures",
            figure,
            "--policy",
            policy,
        ])
    };
    let o = compare("7", "learned");
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains(
            "eta at least the best baseline's at 4 of 5 points; all three targets at 2 of 5"
        ),
        "{out}"
    );
    let md = std::fs::read_to_string(dir.join("compare.md")).unwrap();
    let line = md.lines().find(|l| l.contains("uavs = 10")).unwrap();
    assert!(
        line.contains("-0.030") && line.ends_with("missed"),
        "{line}"
    );
    let line = md.lines().find(|l| l.contains("uavs = 20")).unwrap();
    assert!(
        line.contains("| -0.050 |") && line.ends_with("missed"),
        "{line}"
    );
    let o = compare("8", "learned");
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("run argus sweep first"),
        "{}",
        stderr(&o)
    );
    let o = compare("7", "other");
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("no row of other at uavs = 2"),
        "{}",
        stderr(&o)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `argus replay` holds a world's report to the in-process run without the messages it
/// missed: a report made with misses (inboxes a UAV did not take, a sensing, tiles) is the
/// same run; a changed track, or the same report without its inbox misses, parts at a step it
/// names; a report of another policy parts, and one whose restarted process had sensed before
/// it took over is refused.
#[test]
fn replay_holds_a_report_to_the_in_process_run_without_its_misses() {
    use argus_core::MissionConfig;
    use argus_policies::PolicySpec;
    use argus_runtime::{Miss, Missed, Rejoin};
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("replay");
    std::fs::create_dir_all(&dir).unwrap();
    let config = MissionConfig {
        steps: 80,
        seed: 3,
        ..MissionConfig::default()
    };
    let mut misses = vec![];
    for step in [10, 11, 30, 31, 32, 50] {
        misses.push(Miss {
            step,
            uav: 1,
            what: Missed::Inbox,
        });
    }
    misses.push(Miss {
        step: 20,
        uav: 3,
        what: Missed::Sensing,
    });
    misses.push(Miss {
        step: 40,
        uav: 0,
        what: Missed::Tiles,
    });
    // The world's report of that run records what it did without, as a world_node does.
    let report = argus_runtime::replay(&config, &PolicySpec::Pamts, &misses).unwrap();
    assert!(report.misses.len() > misses.len(), "{:?}", report.misses);
    let write = |name: &str, r: &argus_runtime::MissionReport| {
        let path = dir.join(name);
        std::fs::write(&path, serde_json::to_string(r).unwrap()).unwrap();
        path.display().to_string()
    };
    let replay =
        |path: &str, policy: &str| argus(&["replay", "--report", path, "--policy", policy]);

    let o = replay(&write("same.json", &report), "pamts");
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("the same run: 80 steps of 5 UAVs"), "{out}");
    assert!(
        out.contains("6 inbox") && out.contains("1 sensing"),
        "{out}"
    );

    let mut moved = report.clone();
    moved.tracks[33][2].x += 1;
    let o = replay(&write("moved.json", &moved), "pamts");
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("parts from its replay at step 33"),
        "{}",
        stderr(&o)
    );

    let mut untold = report.clone();
    untold.misses.retain(|m| m.what != Missed::Inbox);
    let o = replay(&write("untold.json", &untold), "pamts");
    assert!(!o.status.success(), "the inbox misses must matter");
    assert!(
        stderr(&o).contains("parts from its replay at step"),
        "{}",
        stderr(&o)
    );

    let o = replay(&write("same.json", &report), "a-cmommt");
    assert!(!o.status.success(), "another policy is another run");

    // A new process that had sensed before it took over cannot be stood for.
    let mut rejoined = report.clone();
    rejoined.rejoins.push(Rejoin {
        step: 40,
        uav: 2,
        incarnation: 9,
        first_tiles: false,
    });
    let o = replay(&write("rejoined.json", &rejoined), "pamts");
    assert!(!o.status.success());
    assert!(stderr(&o).contains("not its first"), "{}", stderr(&o));

    // UAV 2 dies after step 25 and a new process takes over at 40: the same run.
    let mut dead = misses.clone();
    for step in 26..40 {
        for what in [Missed::Tiles, Missed::Action] {
            dead.push(Miss { step, uav: 2, what });
        }
    }
    let restart = Rejoin {
        step: 40,
        uav: 2,
        incarnation: 9,
        first_tiles: true,
    };
    let restarted =
        argus_runtime::replay_with_rejoins(&config, &PolicySpec::Pamts, &dead, &[restart]).unwrap();
    assert_eq!(restarted.rejoins, vec![restart]);
    let o = replay(&write("restarted.json", &restarted), "pamts");
    assert!(o.status.success(), "{}", stderr(&o));

    let o = replay(dir.join("none.json").to_str().unwrap(), "pamts");
    assert!(
        stderr(&o).contains("cannot read the report"),
        "{}",
        stderr(&o)
    );
    assert!(!stderr(&o).contains("panicked"));
}
