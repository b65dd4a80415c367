//! System tests of the distributed runtime: world_node, target_sim_node and 5 uav_node
//! processes, each a separate process, talking DDS inside a private network namespace
//! (launch_scripts/netns.sh; needs root and iproute2, as in CI).
//!
//! - a mission completes and its metrics and UAV tracks equal the in-process simulator's, for
//!   Random, PAMTS and the shipped ONNX policy, and over the nodes' Zenoh build too;
//! - no UAV ever receives tiles from a peer at or beyond d_c (the world's relay record);
//! - a uav_node killed mid-mission does not stop the mission, and its absence is in the report;
//! - a real ROS 2 stack (rclpy from the pip wheels) lists the nodes and typed topics and
//!   receives the score.

use argus_args::{Exec, PolicyArg};
use argus_core::{Mission, MissionConfig};
use argus_runtime::MissionReport;
use std::path::Path;
use std::process::Command;
use std::sync::OnceLock;
use std::time::Duration;

mod common;

use common::{
    assert_nothing_missed, bin, mission_sh, read_report, repo, run_dir, wait_for_line, write_keys,
    Swarm, UAVS,
};

const SEED: u64 = 11;

/// Runs a whole mission with launch_scripts/mission.sh and returns its report.
fn launch(name: &str, policy: &str, world_opts: &[&str]) -> MissionReport {
    let dir = run_dir(name);
    let seed = SEED.to_string();
    let opts: Vec<&str> = ["--seed", seed.as_str()]
        .into_iter()
        .chain(world_opts.iter().copied())
        .collect();
    let out = mission_sh(name, &dir, UAVS, policy, &[], &opts);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "mission {name} failed: {}\n{stdout}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("completed: 200 steps"),
        "the script prints the metrics: {stdout}"
    );
    read_report(&dir)
}

fn in_process(config: &MissionConfig, policy: &str) -> argus_core::Episode {
    let policy: PolicyArg = policy.parse().unwrap();
    let loaded = policy.load(Exec::Sample).unwrap();
    Mission::run(config.clone(), &loaded).unwrap()
}

fn expected_config() -> MissionConfig {
    MissionConfig {
        uavs: UAVS as u32,
        seed: SEED,
        ..MissionConfig::default()
    }
}

fn pamts_report() -> &'static MissionReport {
    static REPORT: OnceLock<MissionReport> = OnceLock::new();
    REPORT.get_or_init(|| launch("pamts", "pamts", &[]))
}

fn assert_equals_in_process(report: &MissionReport, policy: &str) {
    assert_eq!(
        report.config,
        expected_config(),
        "{policy}: the mission the world ran"
    );
    let reference = in_process(&report.config, policy);
    assert_eq!(report.steps_run, report.config.steps);
    assert_eq!(
        report.tracks, reference.tracks,
        "{policy}: UAV tracks differ"
    );
    assert_eq!(
        report.metrics, reference.metrics,
        "{policy}: metrics differ"
    );
    let c = &report.counters;
    assert_nothing_missed(c);
    assert_eq!(c.foreign + c.stale + c.malformed, 0, "{c:?}");
    // Every step's time is accounted for by its phases.
    assert_eq!(report.phase_us.len(), report.step_us.len());
    for (p, &total) in report.phase_us.iter().zip(&report.step_us) {
        let sum = u64::from(p.tiles) + u64::from(p.relay) + u64::from(p.actions);
        assert!(sum <= total, "{p:?} within {total} us");
    }
}

#[test]
fn distributed_missions_equal_the_in_process_runs() {
    assert_equals_in_process(pamts_report(), "pamts");
    assert_equals_in_process(&launch("random", "random", &[]), "random");
    let onnx = format!("onnx:{}", repo().join("models/policy.onnx").display());
    assert_equals_in_process(&launch("onnx", &onnx, &[]), &onnx);
}

#[test]
fn a_distributed_mission_over_a_lossy_radio_equals_the_in_process_run() {
    let r = launch("lossy", "pamts", &["--set", "link_loss=0.5"]);
    let cfg = MissionConfig {
        link_loss: 0.5,
        ..expected_config()
    };
    assert_eq!(r.config, cfg);
    let reference = in_process(&cfg, "pamts");
    assert!(r.tracks == reference.tracks, "tracks differ");
    assert_eq!(r.metrics, reference.metrics);
    assert!(
        r.deliveries.len() < pamts_report().deliveries.len(),
        "links were lost"
    );
}

#[test]
fn a_mission_over_zenoh_equals_the_in_process_run() {
    // The same node code built on ros2-client's Zenoh backend: world_node is the router,
    // every other node its client (launch_scripts/mission.sh --transport zenoh).
    let dir = run_dir("zenoh");
    let seed = SEED.to_string();
    let out = common::mission_sh_from(
        &common::zenoh_bin_dir(),
        "zenoh",
        &dir,
        UAVS,
        "pamts",
        &["--transport", "zenoh"],
        &["--seed", &seed],
    );
    assert!(
        out.status.success(),
        "mission over zenoh failed: {}\n{}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let report = read_report(&dir);
    assert_equals_in_process(&report, "pamts");
    assert_eq!(report.tracks, pamts_report().tracks, "zenoh and DDS agree");
}

#[test]
fn no_uav_receives_tiles_from_beyond_comm_range() {
    let report = pamts_report();
    let d_c = report.config.comm_range;
    assert!(
        report.deliveries.len() > 100,
        "the mission must exercise the radio: {} deliveries",
        report.deliveries.len()
    );
    for d in &report.deliveries {
        assert!(
            d.distance < d_c,
            "{d:?}: delivered at or beyond d_c = {d_c}"
        );
        let (r, s) = (d.receiver as usize, d.sender as usize);
        let cells = &report.tracks[d.step as usize];
        assert_eq!(
            cells[r].dist(cells[s]),
            d.distance,
            "the record matches the tracks"
        );
    }
    // And every pair in range at a step got a delivery: filtering, not silence.
    let in_range: usize = report
        .tracks
        .iter()
        .map(|cells| {
            let mut n = 0;
            for (i, a) in cells.iter().enumerate() {
                for (j, b) in cells.iter().enumerate() {
                    n += usize::from(i != j && a.dist(*b) < d_c);
                }
            }
            n
        })
        .sum();
    assert_eq!(report.deliveries.len(), in_range);
}

#[test]
fn a_killed_uav_node_does_not_stop_the_mission() {
    let mut swarm = Swarm::new("kill");
    let report = swarm.dir.join("report.json");
    let uavs = UAVS.to_string();
    let seed = SEED.to_string();
    swarm.spawn(
        "world_node",
        &bin("world_node"),
        &[
            "--set",
            &format!("uavs={uavs}"),
            "--seed",
            &seed,
            "--deadline-ms",
            "500",
            "--report",
            report.to_str().unwrap(),
        ],
    );
    swarm.spawn_followers("pamts");
    // Kill UAV 2 (SIGKILL: no goodbye) once the mission is under way.
    wait_for_line(
        &swarm.dir.join("world_node.log"),
        "step=50",
        Duration::from_secs(60),
    );
    swarm.child("uav_2").kill().unwrap();
    let status = swarm.wait("world_node");
    assert!(status.success(), "world_node: {status}");
    let r = read_report(&swarm.dir);
    assert_eq!(r.steps_run, r.config.steps, "the mission ran to its end");
    let c = &r.counters;
    assert!(
        c.missed_actions[2] > 0 && c.missed_tiles[2] > 0,
        "UAV 2's absence is counted: {c:?}"
    );
    assert!(
        c.missed_actions[2] <= 200 - 50,
        "it was present until the kill: {c:?}"
    );
    for (i, (&a, &t)) in c.missed_actions.iter().zip(&c.missed_tiles).enumerate() {
        if i != 2 {
            assert_eq!((a, t), (0, 0), "UAV {i} missed nothing");
        }
    }
    let last = r.tracks.len() - 1;
    let gone = last - c.missed_actions[2] as usize;
    assert!(
        r.tracks[gone..].iter().all(|t| t[2] == r.tracks[gone][2]),
        "a dead UAV stays where it is"
    );
}

#[test]
fn rclpy_sees_the_nodes_and_topics_and_receives_the_score() {
    let python = repo().join(".venv/bin/python");
    assert!(
        python.exists(),
        "scripts/setup.sh installs rclpy into .venv"
    );
    let mut swarm = Swarm::new("rclpy");
    let uavs = UAVS.to_string();
    // Real-time at 50 Hz for 500 steps (10 s), so that the mission outlasts the probe's
    // discovery even on a slow machine; the probe returns as soon as it has seen everything.
    // The probe starts first: ros2-client's /rosout writers keep a line for 10 s only, and
    // target_sim_node logs only when it joins and every 100 steps (2 s here), while rclpy's
    // start and discovery can take longer on a slow machine.
    let uavs_set = format!("uavs={uavs}");
    let probe = repo().join("tests/ros/rclpy_probe.py");
    swarm.spawn(
        "rclpy_probe",
        &python,
        &[probe.to_str().unwrap(), &uavs, "30"],
    );
    swarm.spawn(
        "world_node",
        &bin("world_node"),
        &["--set", &uavs_set, "--set", "steps=500", "--rate-hz", "50"],
    );
    swarm.spawn_followers("random");
    let seen = swarm.probe_output("rclpy_probe");
    let nodes = seen["nodes"].as_array().unwrap();
    assert!(nodes.iter().any(|n| n == "/uav_4/uav_node"), "{nodes:?}");
    let score = &seen["scores"][0];
    assert_eq!(
        score.as_array().unwrap().len(),
        4,
        "[step, eta, sigma, beta]: {score}"
    );
    // The nodes log to /rosout too.
    let loggers = seen["loggers"].as_object().unwrap();
    for n in ["world_node", "uav_node", "target_sim_node"] {
        assert!(loggers.contains_key(n), "{n} on /rosout: {loggers:?}");
    }
    // world_node's parameters are the mission's, and read-only.
    let params = &seen["parameters"];
    assert_eq!(params["uavs"], 5, "{params}");
    assert_eq!(params["steps"], 500, "{params}");
    assert_eq!(params["mission"], "test-rclpy", "{params}");
    assert_eq!(params["rate_hz"], 50.0, "{params}");
    assert_eq!(params["reward.local_tracking"], 0.6, "{params}");
    assert_eq!(seen["set_refused"]["successful"], false, "{seen}");
    assert!(
        seen["set_refused"]["reason"]
            .as_str()
            .unwrap()
            .contains("read-only"),
        "{seen}"
    );
    let missions = seen["missions"].as_array().unwrap();
    assert_eq!(missions.len(), 1, "{missions:?}");
    assert!(
        missions[0]
            .as_str()
            .unwrap()
            .starts_with("mission=test-rclpy id="),
        "the score names its mission: {missions:?}"
    );
}

#[test]
fn the_interface_package_built_from_pypi_decodes_the_live_argus_msgs_topics() {
    // scripts/build_msgs.sh: argus_msgs from the pip Kilted wheels and cmake, no ROS 2.
    let status = Command::new(repo().join("scripts/build_msgs.sh"))
        .status()
        .expect("scripts/build_msgs.sh runs");
    assert!(status.success(), "scripts/build_msgs.sh failed");
    let mut swarm = Swarm::new("msgs");
    let report = swarm.dir.join("report.json");
    let uavs_set = format!("uavs={UAVS}");
    swarm.spawn(
        "world_node",
        &bin("world_node"),
        &[
            "--set",
            &uavs_set,
            "--set",
            "steps=500",
            "--rate-hz",
            "50",
            "--report",
            report.to_str().unwrap(),
        ],
    );
    swarm.spawn_followers("random");
    let setup = repo().join("target/argus_msgs_install/setup.sh");
    let probe = format!(
        ". {} && exec {} {} 30",
        setup.display(),
        repo().join(".venv-msgs/bin/python").display(),
        repo().join("tests/ros/argus_msgs_probe.py").display()
    );
    swarm.spawn("argus_msgs_probe", Path::new("/bin/sh"), &["-c", &probe]);
    let seen = swarm.probe_output("argus_msgs_probe");
    assert!(swarm.wait("world_node").success());
    let r = read_report(&swarm.dir);
    for m in seen["metrics"].as_array().unwrap() {
        assert_eq!(m["mission_id"], r.mission_id, "{m}");
        assert_eq!(m["auth"], 16, "{m}");
    }
    let inbox = &seen["inboxes"][0];
    assert_eq!(inbox["uav"], 0, "{inbox}");
    // One stamp per cell that a tile's mask selects (a tile carries only the cells the
    // relay has new for the receiver, all 64 early in a mission, fewer later).
    let (tiles, stamps) = (
        inbox["tiles"].as_u64().unwrap(),
        inbox["stamps"].as_u64().unwrap(),
    );
    assert_eq!(stamps, inbox["masked"].as_u64().unwrap(), "{inbox}");
    assert!(
        stamps >= tiles && stamps <= tiles * argus_core::maps::TILE_CELLS as u64,
        "{inbox}"
    );
}

#[test]
fn a_mission_whose_nodes_fail_exits_non_zero_naming_them() {
    // A bad option is refused before any node starts, with the node's own error.
    let dir = run_dir("fail");
    let policy = "onnx:/nonexistent/policy.onnx";
    let out = mission_sh("fail", &dir, 2, policy, &[], &["--join-timeout-s", "30"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(2),
        "the options are refused: {stderr}"
    );
    assert!(
        stderr.contains("uav_node refuses its options")
            && stderr.contains("cannot load ONNX policy"),
        "the script names the node and why: {stderr}"
    );
    assert!(!dir.join("world_node.log").exists(), "no node was started");
    // A node that fails once the mission is under way (the ONNX policy needs crop 21) stops
    // the mission at once, well before the world's join timeout, with that node's own error.
    let dir = run_dir("fail-late");
    let onnx = format!("onnx:{}", repo().join("models/policy.onnx").display());
    let out = mission_sh(
        "fail-late",
        &dir,
        2,
        &onnx,
        &[],
        &["--join-timeout-s", "300", "--set", "crop=11"],
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "the mission cannot run: {stderr}");
    assert!(
        stderr.contains("uav_0 failed") || stderr.contains("uav_1 failed"),
        "the script names the failing node: {stderr}"
    );
    assert!(stderr.contains("crop"), "and gives its own error: {stderr}");
    let world = std::fs::read_to_string(dir.join("world_node.log")).unwrap();
    assert!(
        !world.contains("did not join"),
        "it did not wait for the join timeout: {world}"
    );
}

#[test]
fn a_recorded_mission_opens_in_the_python_mcap_reader_with_every_topic() {
    let dir = run_dir("record");
    let mcap = dir.join("mission.mcap");
    let opts = ["--set", "steps=40", "--record", mcap.to_str().unwrap()];
    let out = mission_sh("record", &dir, UAVS, "pamts", &[], &opts);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let check = common::output_within(
        Command::new(repo().join(".venv/bin/python"))
            .arg(repo().join("tests/ros/mcap_check.py"))
            .arg(&mcap),
        "tests/ros/mcap_check.py",
    );
    assert!(
        check.status.success(),
        "{}",
        String::from_utf8_lossy(&check.stderr)
    );
    let seen: serde_json::Value = serde_json::from_slice(&check.stdout).unwrap();
    let topics = seen["topics"].as_object().unwrap();
    let count = |t: &str| topics.get(t).map_or(0, |v| v["count"].as_u64().unwrap());
    // 40 steps: 41 states (0..=40) of the world; 40 actions and target states (1..=40).
    let mut expected = vec![
        ("/argus/mission".to_owned(), "argus_msgs/msg/MissionSpec", 1),
        (
            "/world/metrics".to_owned(),
            "argus_msgs/msg/MissionMetrics",
            41,
        ),
        (
            "/world/score".to_owned(),
            "std_msgs/msg/Float64MultiArray",
            41,
        ),
        (
            "/world/markers".to_owned(),
            "visualization_msgs/msg/MarkerArray",
            41,
        ),
        (
            "/targets/states".to_owned(),
            "argus_msgs/msg/TargetStates",
            40,
        ),
        ("/tf".to_owned(), "tf2_msgs/msg/TFMessage", 41),
    ];
    for i in 0..UAVS {
        expected.push((format!("/uav_{i}/sensing"), "argus_msgs/msg/Sensing", 41));
        expected.push((format!("/uav_{i}/map_tiles"), "argus_msgs/msg/MapTiles", 41));
        expected.push((format!("/uav_{i}/inbox"), "argus_msgs/msg/Inbox", 41));
        // 40 actions and the acknowledgement of the last inbox.
        expected.push((format!("/uav_{i}/action"), "argus_msgs/msg/UavAction", 41));
        expected.push((
            format!("/uav_{i}/pose"),
            "geometry_msgs/msg/PoseStamped",
            41,
        ));
        expected.push((format!("/uav_{i}/map"), "nav_msgs/msg/OccupancyGrid", 40));
    }
    assert_eq!(topics.len(), expected.len(), "{topics:?}");
    for (topic, schema, n) in &expected {
        assert_eq!(topics[topic]["schema"], *schema, "{topic}");
        // The per-step topics may hold a few repeats: the world asks again for late answers.
        if topic.starts_with("/uav_") && !topic.ends_with("/pose") && !topic.ends_with("/map") {
            assert!(count(topic) >= *n, "{topic}: {} < {n}", count(topic));
        } else {
            assert_eq!(count(topic), *n, "{topic}");
        }
    }
    // One message of every type decoded (and re-encoded to the same bytes) by rosbags from the
    // schemas in the file, which are the interface package's .msg files.
    let decoded = seen["decoded"].as_object().unwrap();
    assert_eq!(decoded.len(), 12, "{decoded:?}");
    // /tf places every UAV: map -> uav_N at its cell's centre, 2 m up, from step 0.
    let start = &read_report(&dir).tracks[0];
    let tf = seen["tf"].as_object().unwrap();
    assert_eq!(tf.len(), UAVS, "{tf:?}");
    for (i, c) in start.iter().enumerate() {
        let t = &tf[&format!("uav_{i}")];
        assert_eq!(t["parent"], "map");
        let xyz: Vec<f64> = serde_json::from_value(t["xyz"].clone()).unwrap();
        assert_eq!(
            xyz,
            [f64::from(c.x) + 0.5, f64::from(c.y) + 0.5, 2.0],
            "uav_{i}"
        );
    }
    assert_eq!(
        decoded["argus_msgs/msg/MissionMetrics"]["fields"]["step"],
        0
    );
    assert_eq!(
        decoded["nav_msgs/msg/OccupancyGrid"]["fields"]["data"],
        "<2500 items>"
    );

    // The recording replays into the very frames of the in-process run of the same seed.
    let (cfg, recorded) = argus_plots::episode::frames_from_recording(&mcap, 2).unwrap();
    let pamts = PolicyArg::Baseline(argus_policies::PolicySpec::Pamts);
    let policy = pamts.load(Exec::Sample).unwrap();
    let reference = argus_plots::episode::frames_in_process(&cfg, &policy, 2).unwrap();
    assert_eq!(recorded.len(), 41);
    assert_eq!(recorded, reference, "frames from the recording");
}

#[test]
fn node_options_out_of_range_are_refused_up_front_naming_the_option() {
    // None of these gets as far as a DDS participant, so no namespace is needed.
    let dir = run_dir("options");
    write_keys(&dir.join("keys"), "opts", 5);
    let key = |k: &str| {
        dir.join("keys")
            .join(format!("{k}.key"))
            .display()
            .to_string()
    };
    let (world, uav) = (key("world"), key("uav_0"));
    let garbage = dir.join("garbage.key");
    std::fs::write(&garbage, "not a key").unwrap();
    let garbage = garbage.display().to_string();
    let w = |extra: &[&str]| {
        let mut v = vec!["--mission", "opts", "--key-file", &world];
        v.extend_from_slice(extra);
        v.into_iter().map(str::to_owned).collect::<Vec<_>>()
    };
    let u = |extra: &[&str]| {
        let mut v = vec![
            "--mission",
            "opts",
            "--key-file",
            &uav,
            "--policy",
            "random",
        ];
        v.extend_from_slice(extra);
        v.into_iter().map(str::to_owned).collect::<Vec<_>>()
    };
    let cases: Vec<(&str, Vec<String>, &str)> = vec![
        (
            "world_node",
            w(&["--join-timeout-s", "18446744073709551615"]),
            "--join-timeout-s",
        ),
        ("world_node", w(&["--deadline-ms", "0"]), "--deadline-ms"),
        (
            "world_node",
            w(&["--rate-hz", "1e-300"]),
            "--rate-hz = 0.000",
        ),
        (
            "world_node",
            w(&["--report", "/nonexistent/dir/report.json"]),
            "cannot write",
        ),
        (
            "world_node",
            w(&["--set", "uav_decay=4294967295"]),
            "uav_decay",
        ),
        (
            "uav_node",
            u(&["--id", "0", "--idle-timeout-s", "0"]),
            "--idle-timeout-s",
        ),
        // Credentials: required, named, well-formed.
        (
            "world_node",
            vec!["--mission".into(), "opts".into()],
            "--key-file FILE is required",
        ),
        ("uav_node", vec!["--id".into(), "0".into()], "--mission"),
        (
            "uav_node",
            vec!["--id".into(), "0".into(), "--mission".into(), "a b".into()],
            "mission name",
        ),
        (
            "target_sim_node",
            vec![
                "--mission".into(),
                "opts".into(),
                "--key-file".into(),
                garbage.clone(),
            ],
            "64 hexadecimal digits",
        ),
        (
            "uav_node",
            vec![
                "--id".into(),
                "0".into(),
                "--mission".into(),
                "opts".into(),
                "--key-file".into(),
                "/nonexistent.key".into(),
            ],
            "/nonexistent.key",
        ),
        (
            "world_node",
            vec![
                "--mission".into(),
                "opts".into(),
                "--write-keys".into(),
                dir.join("keys").display().to_string(),
            ],
            "world.key",
        ),
    ];
    for (node, args, needle) in cases {
        let out = Command::new(bin(node)).args(&args).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{node} {args:?} was accepted");
        assert_ne!(
            out.status.code(),
            Some(101),
            "{node} {args:?} panicked: {stderr}"
        );
        assert!(stderr.contains(needle), "{node} {args:?}: {stderr}");
    }
}
