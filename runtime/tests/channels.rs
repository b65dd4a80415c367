//! The protocol over in-process channels, one thread per UAV: it must reproduce the in-process
//! simulator exactly, relay only within range, survive a UAV that dies, and count hostile
//! messages without being affected by them.

use argus_core::{Cell, Episode, EpisodeMetrics, Mission, MissionConfig, PolicyFactory};
use argus_msgs::{MapTilesMsg, SensingMsg, UavActionMsg};
use argus_policies::PolicySpec;
use argus_runtime::{Counters, Delivery, UavRuntime, WorldRuntime};
use std::sync::mpsc::{channel, Receiver, RecvTimeoutError};
use std::thread;
use std::time::{Duration, Instant};

enum ToUav {
    Sensing(SensingMsg),
    Inbox(Vec<MapTilesMsg>),
}

enum ToWorld {
    Tiles(MapTilesMsg),
    Action(UavActionMsg),
}

struct Outcome {
    metrics: EpisodeMetrics,
    tracks: Vec<Vec<Cell>>,
    counters: Counters,
    deliveries: Vec<Delivery>,
}

const MISSION: u64 = 42;

/// Runs a mission with one thread per UAV. `die`: a UAV that stops answering after a step.
/// `hostile`: inject foreign, stale and malformed messages every step.
fn run(
    cfg: &MissionConfig,
    spec: PolicySpec,
    die: Option<(u16, u32)>,
    hostile: bool,
    deadline: Duration,
) -> Outcome {
    let m = cfg.uavs as usize;
    let mut world = WorldRuntime::new(cfg.clone(), MISSION).unwrap();
    let (to_world, from_uavs) = channel::<ToWorld>();
    let mut to_uavs = Vec::new();
    let mut handles = Vec::new();
    for id in 0..m as u16 {
        let (tx, rx) = channel::<ToUav>();
        to_uavs.push(tx);
        let out = to_world.clone();
        let policy = spec.build(cfg, id);
        let mut uav = UavRuntime::new(cfg.clone(), MISSION, id, policy);
        handles.push(thread::spawn(move || {
            for msg in rx {
                match msg {
                    ToUav::Sensing(s) => {
                        let step = s.step;
                        if die.is_some_and(|(d, at)| d == id && step > at) {
                            return; // the process is gone
                        }
                        let tiles = uav.on_sensing(s).expect("the world's sensing is valid");
                        let _ = out.send(ToWorld::Tiles(tiles));
                    }
                    ToUav::Inbox(inbox) => {
                        let _ = out.send(ToWorld::Action(uav.on_inbox(inbox)));
                    }
                }
            }
        }));
    }
    drop(to_world);
    let collect = |world: &mut WorldRuntime, rx: &Receiver<ToWorld>, tiles_phase: bool| {
        let until = Instant::now() + deadline;
        while !(if tiles_phase {
            world.all_tiles_in()
        } else {
            world.all_actions_in()
        }) {
            let left = until.saturating_duration_since(Instant::now());
            match rx.recv_timeout(left) {
                Ok(ToWorld::Tiles(t)) => {
                    let _ = world.on_tiles(t);
                }
                Ok(ToWorld::Action(a)) => {
                    let _ = world.on_action(a);
                }
                Err(RecvTimeoutError::Timeout | RecvTimeoutError::Disconnected) => break,
            }
        }
    };
    loop {
        let step = world.step();
        for (i, s) in world.sensing().into_iter().enumerate() {
            let _ = to_uavs[i].send(ToUav::Sensing(s));
        }
        if hostile {
            let junk = MapTilesMsg {
                mission_id: MISSION + 1,
                ..MapTilesMsg::default()
            };
            assert!(world.on_tiles(junk).is_err());
            let stale = UavActionMsg {
                mission_id: MISSION,
                uav: 0,
                step: step + 7,
                action: 1,
            };
            assert!(world.on_action(stale).is_err());
            let bad = UavActionMsg {
                mission_id: MISSION,
                uav: 0,
                step,
                action: 200,
            };
            assert!(world.on_action(bad).is_err());
        }
        collect(&mut world, &from_uavs, true);
        for r in 0..m as u16 {
            let inbox = world.relay_for(r);
            let _ = to_uavs[r as usize].send(ToUav::Inbox(inbox));
        }
        if world.is_done() {
            break;
        }
        collect(&mut world, &from_uavs, false);
        world.advance();
    }
    drop(to_uavs);
    for h in handles {
        h.join().unwrap();
    }
    Outcome {
        metrics: world.metrics(),
        tracks: world.tracks().to_vec(),
        counters: world.counters().clone(),
        deliveries: world.deliveries().to_vec(),
    }
}

fn config() -> MissionConfig {
    MissionConfig {
        steps: 60,
        seed: 3,
        ..MissionConfig::default()
    }
}

fn in_process(cfg: &MissionConfig, spec: PolicySpec) -> Episode {
    Mission::run(cfg.clone(), &spec).unwrap()
}

#[test]
fn threads_and_channels_reproduce_the_in_process_simulator() {
    let cfg = config();
    for spec in [
        PolicySpec::RandomIid,
        PolicySpec::Pamts,
        PolicySpec::ACmommt,
    ] {
        let reference = in_process(&cfg, spec);
        let out = run(&cfg, spec, None, false, Duration::from_secs(30));
        assert_eq!(out.tracks, reference.tracks, "{spec}: tracks differ");
        assert_eq!(out.metrics, reference.metrics, "{spec}: metrics differ");
        assert!(out.counters.missed_actions.iter().all(|&n| n == 0));
    }
}

#[test]
fn tiles_only_travel_within_communication_range() {
    let cfg = config();
    let out = run(
        &cfg,
        PolicySpec::Pamts,
        None,
        false,
        Duration::from_secs(30),
    );
    assert!(
        !out.deliveries.is_empty(),
        "the scenario must exercise the radio"
    );
    for d in &out.deliveries {
        assert!(d.distance < cfg.comm_range, "{d:?} at or beyond d_c");
        assert_ne!(d.receiver, d.sender);
    }
}

#[test]
fn a_dead_uav_does_not_stop_the_mission() {
    let cfg = config();
    let out = run(
        &cfg,
        PolicySpec::Pamts,
        Some((2, 20)),
        false,
        Duration::from_millis(100),
    );
    assert_eq!(
        out.tracks.len(),
        cfg.steps as usize + 1,
        "the mission ran to the end"
    );
    // From step 21 on UAV 2 answers nothing: it stays put and every step counts as missed.
    assert!(out.counters.missed_actions[2] >= u64::from(cfg.steps) - 21);
    assert!(out.counters.missed_tiles[2] >= u64::from(cfg.steps) - 21);
    let frozen = &out.tracks[22][2];
    assert!(
        out.tracks[22..].iter().all(|t| &t[2] == frozen),
        "a dead UAV stays where it is"
    );
}

#[test]
fn hostile_messages_are_counted_and_change_nothing() {
    let cfg = config();
    let clean = in_process(&cfg, PolicySpec::Pamts);
    let out = run(&cfg, PolicySpec::Pamts, None, true, Duration::from_secs(30));
    assert_eq!(out.tracks, clean.tracks);
    assert_eq!(out.metrics, clean.metrics);
    let steps = u64::from(cfg.steps) + 1;
    assert_eq!(out.counters.foreign, steps);
    assert_eq!(out.counters.stale, steps);
    assert_eq!(out.counters.malformed, steps);
}
