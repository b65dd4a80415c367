//! System tests of the mission's security (docs/security.md), every process in a private
//! network namespace:
//! - an intruder without the credentials, forging and replaying the mission's traffic from
//!   the first step on, changes nothing (the tracks and metrics are the in-process run's) and
//!   every refusal is counted;
//! - two missions in one namespace and domain each run exactly their in-process mission, the
//!   second's last UAV joining late;
//! - nodes whose world is killed give up at their idle timeout although the other mission's
//!   traffic goes on arriving.
//!
//! They run one at a time: each starts one or two missions' processes (debug builds), and
//! three of them at once on two cores starved RustDDS's discovery (see the README's faults).

use argus_args::{Exec, PolicyArg};
use argus_core::{Mission, MissionConfig};
use argus_runtime::MissionReport;
use std::time::Duration;

mod common;

use common::{assert_nothing_missed, bin, wait_for_line, Swarm, Team, UAVS};

fn in_process(seed: u64) -> argus_core::Episode {
    let config = MissionConfig {
        uavs: UAVS as u32,
        seed,
        ..MissionConfig::default()
    };
    let policy = PolicyArg::Baseline(argus_policies::PolicySpec::Pamts)
        .load(Exec::Sample)
        .unwrap();
    Mission::run(config, &policy).unwrap()
}

/// Starts the nodes of `team`'s mission (PAMTS, seed `seed`), logs prefixed with `prefix`,
/// the world (unless it runs already) first; it writes `<prefix>report.json`. With
/// `last_uav_after`, the last UAV starts that long after the others.
fn start_mission(
    swarm: &mut Swarm,
    team: &Team,
    prefix: &str,
    seed: u64,
    with_world: bool,
    last_uav_after: Option<Duration>,
) {
    let report = swarm.dir.join(format!("{prefix}report.json"));
    let (uavs, seed) = (format!("uavs={UAVS}"), seed.to_string());
    let world_args = [
        "--set",
        &uavs,
        "--seed",
        &seed,
        "--report",
        report.to_str().unwrap(),
    ];
    let world = bin("world_node");
    if with_world {
        swarm.spawn_for(
            team,
            &format!("{prefix}world_node"),
            Some("world"),
            &world,
            &world_args,
        );
    }
    let Some(after) = last_uav_after else {
        swarm.spawn_followers_for(team, prefix, "pamts");
        return;
    };
    swarm.spawn_for(
        team,
        &format!("{prefix}target_sim_node"),
        Some("target_sim"),
        &bin("target_sim_node"),
        &[],
    );
    for i in 0..UAVS - 1 {
        swarm.spawn_uav_for(team, prefix, i, "pamts");
    }
    std::thread::sleep(after);
    swarm.spawn_uav_for(team, prefix, UAVS - 1, "pamts");
}

fn report_of(swarm: &mut Swarm, prefix: &str) -> MissionReport {
    let status = swarm.wait(&format!("{prefix}world_node"));
    assert!(status.success(), "{prefix}world_node: {status}");
    let path = swarm.dir.join(format!("{prefix}report.json"));
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn an_intruder_without_the_credentials_changes_nothing_and_is_counted() {
    let _turn = common::one_at_a_time();
    let mut swarm = Swarm::new("intrude");
    let team = swarm.team.clone();
    // The world first, then the intruder (which reads the public mission spec and publishes
    // a forged one of the same name), then the mission's other nodes, which must pick the
    // real spec.
    let report = swarm.dir.join("report.json");
    let uavs = format!("uavs={UAVS}");
    swarm.spawn(
        "world_node",
        &bin("world_node"),
        &[
            "--set",
            &uavs,
            "--seed",
            "11",
            "--report",
            report.to_str().unwrap(),
        ],
    );
    swarm.spawn("intruder", &bin("intruder"), &["--target", "0"]);
    wait_for_line(
        &swarm.dir.join("intruder.log"),
        "forging",
        Duration::from_secs(60),
    );
    start_mission(&mut swarm, &team, "", 11, false, None);
    let r = report_of(&mut swarm, "");
    assert!(
        swarm.wait("intruder").success(),
        "the intruder ran to the end"
    );
    let mut out = String::new();
    let intruder = swarm.child("intruder");
    std::io::Read::read_to_string(intruder.stdout.as_mut().unwrap(), &mut out).unwrap();
    let sent: serde_json::Value = serde_json::from_str(&out).expect("the intruder's counts");

    let reference = in_process(11);
    assert!(r.complete, "the mission ran to its end");
    assert_eq!(r.tracks, reference.tracks, "forgeries changed the tracks");
    assert_eq!(
        r.metrics, reference.metrics,
        "forgeries changed the metrics"
    );
    let c = &r.counters;
    assert_nothing_missed(c);
    let n = |k: &str| sent[k].as_u64().unwrap_or(0);
    assert!(
        n("action") >= 100 && n("tiles") >= 100,
        "the intruder forged all along: {sent}"
    );
    // Forged tiles, actions and target states reach the world; nearly all of them arrive
    // while it runs, and every one that does is counted as forged.
    let forged_sent = n("action") + n("tiles") + n("targets");
    assert!(
        c.forged >= forged_sent / 2 && c.forged <= forged_sent,
        "forged {} of {forged_sent} sent: {c:?}",
        c.forged
    );
    // Replays of genuine answers are authentic copies: counted as repeats or late, and
    // ignored.
    assert!(n("replayed_actions") + n("replayed_tiles") >= 100, "{sent}");
    assert!(c.duplicate + c.late + c.stale >= 100, "{c:?}");
    assert_eq!(c.impostor, 0, "{c:?}");
    // UAV 0 refused the forged sensing and inboxes sent to it.
    assert!(swarm.wait("uav_0").success());
    let log = std::fs::read_to_string(swarm.dir.join("uav_0.log")).unwrap();
    let done = log
        .lines()
        .find(|l| l.contains("mission completed"))
        .expect("uav_0 completed");
    let refused: u64 = done
        .split("forged=")
        .nth(1)
        .and_then(|v| v.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .expect("uav_0 logs what it refused as forged");
    assert!(
        refused >= (n("sensing") + n("inbox")) / 2 && refused <= n("sensing") + n("inbox"),
        "uav_0 refused {refused} forged messages of {sent}"
    );
    eprintln!("intruder sent {sent}; world counters {c:?}; uav_0 refused {refused} as forged");
}

/// The second mission's last UAV starts 11 s after its other nodes, when the first mission
/// is under way: its world sees every topic matched by the first mission's nodes at once, and
/// must still wait for its own UAV's first answer (longer than the 10 s of
/// `argus_runtime::FIRST_CONTACT`), amid the first mission's traffic.
#[test]
fn two_missions_in_one_namespace_each_run_their_own() {
    let _turn = common::one_at_a_time();
    let mut swarm = Swarm::new("twomissions");
    let a = swarm.team.clone();
    let b = swarm.team("test-second");
    start_mission(&mut swarm, &a, "a_", 7, true, None);
    start_mission(&mut swarm, &b, "b_", 8, true, Some(Duration::from_secs(11)));
    for (prefix, seed) in [("a_", 7), ("b_", 8)] {
        let r = report_of(&mut swarm, prefix);
        let reference = in_process(seed);
        assert!(r.complete, "{prefix}: complete");
        assert_eq!(r.config.seed, seed);
        assert!(
            r.tracks == reference.tracks,
            "{prefix}: tracks: {:?}",
            r.counters
        );
        assert_eq!(r.metrics, reference.metrics, "{prefix}: metrics");
        let c = &r.counters;
        assert_nothing_missed(c);
        assert!(
            c.foreign > 0,
            "{prefix}: the other mission's traffic was seen and refused: {c:?}"
        );
        assert_eq!(c.forged + c.impostor, 0, "{prefix}: {c:?}");
    }
}

/// A mission's world is killed while another mission runs in the same namespace and domain:
/// its UAVs and target simulation still receive the other mission's traffic on their topics,
/// refuse it, and give up at their idle timeout as if nothing arrived.
#[test]
fn nodes_whose_world_is_gone_give_up_amid_another_missions_traffic() {
    let _turn = common::one_at_a_time();
    let mut swarm = Swarm::new("orphans");
    let a = swarm.team.clone();
    let b = swarm.team("test-orphans");
    // The first mission in real time (5 Hz, 200 steps): its traffic goes on for 40 s.
    let uavs = format!("uavs={UAVS}");
    swarm.spawn_for(
        &a,
        "a_world_node",
        Some("world"),
        &bin("world_node"),
        &["--set", &uavs, "--seed", "7", "--rate-hz", "5"],
    );
    swarm.spawn_followers_for(&a, "a_", "pamts");
    let idle = ["--idle-timeout-s", "2"];
    swarm.spawn_for(
        &b,
        "b_world_node",
        Some("world"),
        &bin("world_node"),
        &["--set", &uavs, "--seed", "8"],
    );
    swarm.spawn_for(
        &b,
        "b_target_sim_node",
        Some("target_sim"),
        &bin("target_sim_node"),
        &idle,
    );
    for i in 0..UAVS {
        let id = i.to_string();
        swarm.spawn_for(
            &b,
            &format!("b_uav_{i}"),
            Some(&format!("uav_{i}")),
            &bin("uav_node"),
            &["--id", &id, "--policy", "pamts", idle[0], idle[1]],
        );
    }
    wait_for_line(
        &swarm.dir.join("a_world_node.log"),
        "the mission starts",
        Duration::from_secs(60),
    );
    // Every node of the second mission has its spec (which goes with its world).
    let followers: Vec<String> = (0..UAVS)
        .map(|i| format!("b_uav_{i}"))
        .chain(["b_target_sim_node".to_owned()])
        .collect();
    for node in &followers {
        wait_for_line(
            &swarm.dir.join(format!("{node}.log")),
            "joined the mission",
            Duration::from_secs(60),
        );
    }
    swarm.child("b_world_node").kill().unwrap();
    for node in &followers {
        let status = swarm.wait(node);
        assert!(!status.success(), "{node}: {status}");
        let log = std::fs::read_to_string(swarm.dir.join(format!("{node}.log"))).unwrap();
        assert!(
            log.contains("nothing from world_node for 2 s"),
            "{node} gave up at its idle timeout: {log}"
        );
    }
    assert!(
        swarm.child("a_world_node").try_wait().unwrap().is_none(),
        "the other mission still runs, so its traffic went on"
    );
}
