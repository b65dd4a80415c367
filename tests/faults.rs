//! System tests of the fault model (README, "Fault model"): each fault injected into a running
//! 5-UAV mission by launch_scripts/mission.sh (`--fault`, `--netfault`), and its promise
//! checked from the world's report.
//!
//! - a UAV killed in real time costs the other UAVs nothing, and the mission equals the
//!   in-process replay without the dead UAV's messages;
//! - on a host that starves every node of CPU, a real-time mission equals the replay of the
//!   misses the world recorded;
//! - a restarted uav_node rejoins within a bounded number of steps;
//! - a paused uav_node (its DDS threads end) is restarted and takes part again;
//! - a paused world_node builds its participant again and the mission goes on;
//! - UDP loss (30%), delay, duplication and reordering under two UAVs leave a lockstep
//!   mission equal to the in-process run, bit for bit;
//! - three simulated hosts (namespaces on a bridge) give the single-host run bit for bit, and
//!   a host cut off for a second costs its UAVs those steps and nobody else anything;
//! - a lost target_sim_node fails the mission with a report over the steps actually run;
//! - a killed world_node leaves a readable report up to a whole step, marked incomplete, and a
//!   recording readable up to its last whole chunk.

mod common;

use argus_core::{EpisodeMetrics, Mission, MissionConfig};
use argus_policies::PolicySpec;
use argus_runtime::{replay, Missed, MissionReport};
use common::{mission_sh, read_report, run_dir};
use std::path::Path;
use std::process::{Command, Output};

const UAVS: usize = 5;

fn run(name: &str, faults: &[&str], world_opts: &[&str]) -> (Output, std::path::PathBuf) {
    // Real-time missions and discovery under loss must not compete for the two cores.
    let _turn = common::one_at_a_time();
    let dir = run_dir(name);
    let out = mission_sh(name, &dir, UAVS, "pamts", faults, world_opts);
    (out, dir)
}

fn assert_completed(out: &Output, dir: &Path) -> MissionReport {
    assert!(
        out.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&out.stderr),
        std::fs::read_to_string(dir.join("faults.log")).unwrap_or_default()
    );
    let r = read_report(dir);
    assert!(
        r.complete && r.steps_run == r.config.steps,
        "{:?}",
        r.counters
    );
    r
}

/// `r`'s tracks and metrics equal `tracks` and `metrics`; otherwise names the first step at
/// which they part.
fn assert_same_run(r: &MissionReport, tracks: &[Vec<argus_core::Cell>], metrics: &EpisodeMetrics) {
    if let Some(t) = r.first_step_apart(tracks) {
        panic!(
            "the tracks part at step {t}: {:?} against {:?}; misses {:?}",
            r.tracks.get(t),
            tracks.get(t),
            r.misses
        );
    }
    assert_eq!(&r.metrics, metrics, "metrics");
}

/// Misses a busy, shared machine may add to a real-time run outside any fault window, as a
/// share of its UAV-steps: map tiles taken late (seen in clean-clone CI runs while other jobs
/// ran), and actions when the host steals the CPUs from the 25 ms phases of these debug-build
/// 20 Hz missions (1-6% of the UAV-steps in runs here with 6% steal time; none in earlier CI
/// runs). A fault that cost the others would be every one of their steps after it.
const SCHEDULING_SLACK: f64 = 0.1;

/// The misses of `uavs` lie in `from..=to`; outside that at most [`SCHEDULING_SLACK`] of the
/// UAV-steps missed an action, and as many tiles.
fn assert_misses_within(r: &MissionReport, uavs: &[u16], from: u32, to: u32) {
    let slack = (SCHEDULING_SLACK * f64::from(r.steps_run) * UAVS as f64).ceil() as usize;
    let outside: Vec<_> = r
        .misses
        .iter()
        .filter(|m| !(uavs.contains(&m.uav) && (from..=to).contains(&m.step)))
        .collect();
    let actions = outside.iter().filter(|m| m.what == Missed::Action).count();
    assert!(
        actions <= slack,
        "{actions} actions missed outside UAVs {uavs:?}'s {from}..={to} (at most {slack}): \
         {outside:?}: {:?}",
        r.counters
    );
    let tiles = outside.iter().filter(|m| m.what == Missed::Tiles).count();
    assert!(tiles <= slack, "{outside:?}: {:?}", r.counters);
}

#[test]
fn real_time_a_killed_uav_costs_the_others_nothing() {
    let (out, dir) = run(
        "rt-kill",
        &["--fault", "kill:uav_2@50"],
        &["--seed", "7", "--rate-hz", "20", "--set", "steps=150"],
    );
    let r = assert_completed(&out, &dir);
    assert_misses_within(&r, &[2], 50, 150);
    assert!(r.counters.missed_actions[2] >= 90, "{:?}", r.counters);
    // The same mission in one process, without exactly the messages the world did without.
    let reference = replay(&r.config, &PolicySpec::Pamts, &r.misses).unwrap();
    assert_same_run(&r, &reference.tracks, &reference.metrics);
}

/// On a host that steals the CPUs (every node in one cgroup that may run a few ms of each
/// 100 ms), UAVs miss phases, answer late and take a later step's sensing before an inbox;
/// the world records it all, and the run equals the replay of its misses.
///
/// Whether a quota starves the nodes depends on how fast the host runs them: 25% cost the
/// UAVs nothing on a clean-clone CI machine, 10% cost them hundreds of phases here. So the
/// quota halves until the run has misses, and the test fails if even the smallest has none.
#[test]
fn real_time_on_a_starved_host_equals_the_replay_of_its_misses() {
    const QUOTAS: [u32; 3] = [10, 5, 2];
    for quota in QUOTAS {
        let (out, dir) = run(
            &format!("rt-starved-{quota}"),
            &["--cpu-quota", &quota.to_string()],
            &["--seed", "7", "--rate-hz", "20", "--set", "steps=150"],
        );
        let r = assert_completed(&out, &dir);
        if r.misses.len() < 10 && quota != QUOTAS[QUOTAS.len() - 1] {
            eprintln!(
                "a {quota}% quota cost {} phases; trying less",
                r.misses.len()
            );
            continue;
        }
        assert!(
            r.misses.len() >= 10,
            "even a {quota}% quota must cost the UAVs some phases: {:?}",
            r.counters
        );
        let reference = replay(&r.config, &PolicySpec::Pamts, &r.misses).unwrap();
        assert_same_run(&r, &reference.tracks, &reference.metrics);
        return;
    }
}

#[test]
fn a_restarted_uav_node_rejoins_within_a_few_steps() {
    let (out, dir) = run(
        "restart",
        &["--fault", "restart:uav_2@50"],
        &["--seed", "7", "--rate-hz", "20", "--set", "steps=150"],
    );
    let r = assert_completed(&out, &dir);
    assert_eq!(r.counters.rejoins, vec![0, 0, 1, 0, 0]);
    let back = r.rejoins[0].step;
    assert!((50..=80).contains(&back), "rejoined at step {back}");
    assert_misses_within(&r, &[2], 50, back);
    let log = std::fs::read_to_string(dir.join("uav_2_r50.log")).unwrap();
    assert!(log.contains("mission completed"), "{log}");
}

#[test]
fn a_paused_uav_node_takes_part_again() {
    let (out, dir) = run(
        "pause",
        &["--fault", "pause:uav_2@50:1"],
        &["--seed", "7", "--rate-hz", "20", "--set", "steps=200"],
    );
    let r = assert_completed(&out, &dir);
    // 1 s at 20 Hz is 20 steps; a restart after lost DDS threads takes a few more.
    assert_misses_within(&r, &[2], 50, 100);
}

#[test]
fn a_paused_world_node_builds_its_participant_again_and_the_mission_goes_on() {
    let (out, dir) = run(
        "world-pause",
        &["--fault", "pause:world_node@50:1"],
        &["--seed", "7", "--rate-hz", "20", "--set", "steps=150"],
    );
    let r = assert_completed(&out, &dir);
    // The pause stops the clock itself; until the world sees its DDS threads gone, its
    // messages go nowhere: the UAVs lose the few steps around it, and nothing after.
    assert_misses_within(&r, &[0, 1, 2, 3, 4], 50, 60);
    let log = std::fs::read_to_string(dir.join("world_node.log")).unwrap();
    assert!(
        log.contains("the mission goes on over a new participant") || r.misses.is_empty(),
        "the world built its participant again, or its DDS threads survived the pause"
    );
}

#[test]
fn lockstep_under_udp_loss_delay_duplication_and_reordering_equals_the_in_process_run() {
    let (out, dir) = run(
        "lossy",
        &[
            "--netfault",
            "uav_1=loss=0.3,seed=1",
            "--netfault",
            "uav_3=delay_ms=20,jitter_ms=10,dup=0.1,reorder=0.25,seed=2",
        ],
        // Discovery itself (reliable, heartbeat-paced) is slow under 30% loss.
        &["--seed", "11", "--join-timeout-s", "180"],
    );
    let r = assert_completed(&out, &dir);
    let reference = in_process_prefix(&r.config, r.config.steps);
    assert_same_run(&r, &reference.tracks, &reference.metrics);
    assert!(r.misses.is_empty(), "{:?}", r.misses);
    for uav in ["uav_1", "uav_3"] {
        let log = std::fs::read_to_string(dir.join(format!("{uav}.log"))).unwrap();
        assert!(
            log.contains("netfault:"),
            "{uav} ran under the fault library: {log}"
        );
    }
}

#[test]
fn three_simulated_hosts_give_the_single_host_run_bit_for_bit() {
    let (out, dir) = run("hosts", &["--hosts", "3"], &["--seed", "11"]);
    let r = assert_completed(&out, &dir);
    let reference = in_process_prefix(&r.config, r.config.steps);
    assert_same_run(&r, &reference.tracks, &reference.metrics);
    assert!(r.misses.is_empty(), "{:?}", r.misses);
    // The world ran on host 0, UAV 1 on host 2 (the UAVs alternate over hosts 1 and 2).
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(log.contains("3 simulated hosts"), "{log}");
}

#[test]
fn a_partitioned_host_costs_its_uavs_the_steps_it_was_cut_off_and_nobody_else_anything() {
    let (out, dir) = run(
        "partition",
        &["--hosts", "3", "--partition", "1@50:1"],
        &["--seed", "7", "--rate-hz", "20", "--set", "steps=150"],
    );
    let r = assert_completed(&out, &dir);
    // Host 1 holds UAVs 0, 2 and 4: cut off for 1 s at 20 Hz, about 20 steps each.
    assert_misses_within(&r, &[0, 2, 4], 50, 80);
    for uav in [0, 2, 4] {
        let n = r.counters.missed_actions[uav];
        assert!((10..=30).contains(&n), "UAV {uav} missed {n} actions");
    }
}

/// The in-process run of `config` cut to its first `steps` steps.
fn in_process_prefix(config: &MissionConfig, steps: u32) -> argus_core::Episode {
    let cut = MissionConfig {
        steps,
        ..config.clone()
    };
    Mission::run(cut, &PolicySpec::Pamts).unwrap()
}

#[test]
fn a_lost_target_sim_node_ends_the_mission_with_a_report_over_the_steps_run() {
    let (out, dir) = run(
        "targets-lost",
        &["--fault", "kill:target_sim_node@100"],
        &["--seed", "7", "--deadline-ms", "300", "--set", "steps=400"],
    );
    assert!(
        !out.status.success(),
        "the world cannot go on without targets"
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("target_sim_node"), "{stderr}");
    let r = read_report(&dir);
    assert!(!r.complete);
    assert!((100..400).contains(&r.steps_run), "{}", r.steps_run);
    assert_eq!(r.step_us.len(), r.steps_run as usize);
    let reference = in_process_prefix(&r.config, r.steps_run);
    assert_same_run(&r, &reference.tracks, &reference.metrics);
    assert!(r.misses.is_empty());
}

#[test]
fn a_killed_world_node_leaves_a_readable_report_and_recording() {
    let dir = run_dir("world-lost-rec");
    let mcap = dir.join("mission.mcap");
    let (out, dir) = run(
        "world-lost",
        &["--fault", "kill:world_node@600"],
        &[
            "--seed",
            "7",
            "--set",
            "steps=60000",
            "--viz-every",
            "0",
            "--record",
            mcap.to_str().unwrap(),
        ],
    );
    assert!(!out.status.success());
    let r = read_report(&dir);
    assert!(!r.complete);
    // The kill lands once mission.sh has seen step 600 in the world's log (it polls every
    // 20 ms), and the report is checkpointed every 500 ms: it holds the steps up to its last
    // checkpoint, a few past 600 if one fell between. It can be no later than the world's
    // last logged step (+ 1, for a checkpoint written before that step's line).
    let log = std::fs::read_to_string(dir.join("world_node.log")).unwrap();
    let last_logged: u32 = log
        .rsplit("progress step=")
        .next()
        .and_then(|rest| rest.split(|c: char| !c.is_ascii_digit()).next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no progress line in the world's log"));
    assert!(last_logged >= 600, "killed at step {last_logged}");
    assert!(
        r.steps_run > 0 && r.steps_run <= last_logged + 1 && r.steps_run < r.config.steps,
        "{} steps in the report, the world's log at {last_logged}",
        r.steps_run
    );
    assert_eq!(r.tracks.len(), r.steps_run as usize + 1);
    let reference = in_process_prefix(&r.config, r.steps_run);
    assert_same_run(&r, &reference.tracks, &reference.metrics);
    assert!(r.misses.iter().all(|m| m.what != Missed::Action));
    // The recording, cut mid-chunk, reads up to its last whole chunk: in Rust (what
    // `argus render --mcap` uses) and in the Python MCAP stream reader.
    let rec = argus_record::Recording::open(&mcap).unwrap();
    let topics = rec.topics().unwrap();
    let metrics = topics
        .iter()
        .find(|(t, _, _)| t == "/world/metrics")
        .map_or(0, |t| t.2);
    assert!(metrics > 10, "{topics:?}");
    let python = common::repo().join(".venv/bin/python");
    let read = common::output_within(
        Command::new(python)
            .args(["-c", PYTHON_STREAM_READ])
            .arg(&mcap),
        "the Python MCAP reader",
    );
    let n: u64 = String::from_utf8_lossy(&read.stdout)
        .trim()
        .parse()
        .unwrap_or(0);
    let total: u64 = topics.iter().map(|t| t.2).sum();
    assert_eq!(n, total, "{}", String::from_utf8_lossy(&read.stderr));
}

/// Counts the messages of an MCAP file with the Python stream reader, up to where it ends.
const PYTHON_STREAM_READ: &str = r#"
import sys
from mcap.reader import NonSeekingReader
n = 0
try:
    with open(sys.argv[1], "rb") as f:
        for _ in NonSeekingReader(f).iter_messages(log_time_order=False):
            n += 1
except Exception as e:
    print(f"ends after {n} messages: {e}", file=sys.stderr)
print(n)
"#;
