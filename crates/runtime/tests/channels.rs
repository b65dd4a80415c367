//! The protocol over in-process channels, one thread per UAV: it must reproduce the in-process
//! simulator exactly, relay only within range, survive a UAV that dies, and count hostile
//! messages without being affected by them.

use argus_core::{Cell, Episode, EpisodeMetrics, Mission, MissionConfig, PolicyFactory};
use argus_msgs::{InboxMsg, MapTilesMsg, MissionMetricsMsg, SensingMsg, UavActionMsg};
use argus_policies::PolicySpec;
use argus_runtime::{
    drive, Counters, Delivery, Incoming, Pace, TargetSimRuntime, UavRuntime, WorldLink,
    WorldRuntime,
};
use std::collections::VecDeque;
use std::sync::mpsc::{channel, Receiver, Sender};
use std::thread;
use std::time::{Duration, Instant};

enum ToUav {
    Sensing(SensingMsg),
    Inbox(InboxMsg),
}

struct Outcome {
    metrics: EpisodeMetrics,
    tracks: Vec<Vec<Cell>>,
    counters: Counters,
    deliveries: Vec<Delivery>,
}

const MISSION: u64 = 42;

/// The world's side of the channels. `hostile`: with every sensing of UAV 0, queue a foreign,
/// a stale and a malformed message.
struct ChannelLink {
    to_uavs: Vec<Sender<ToUav>>,
    from_uavs: Receiver<Incoming>,
    hostile: bool,
    injected: VecDeque<Incoming>,
    /// A separate target simulation, fed by the metrics as `target_sim_node` is.
    targets: Option<TargetSimRuntime>,
}

impl WorldLink for ChannelLink {
    fn send_sensing(&mut self, msg: SensingMsg) {
        if self.hostile && msg.uav == 0 {
            let step = msg.step;
            self.injected.push_back(Incoming::Tiles(MapTilesMsg {
                mission_id: MISSION + 1,
                ..MapTilesMsg::default()
            }));
            self.injected.push_back(Incoming::Action(UavActionMsg {
                mission_id: MISSION,
                uav: 0,
                step: step + 7,
                action: 1,
            }));
            self.injected.push_back(Incoming::Action(UavActionMsg {
                mission_id: MISSION,
                uav: 0,
                step,
                action: 200,
            }));
        }
        let _ = self.to_uavs[msg.uav as usize].send(ToUav::Sensing(msg));
    }

    fn send_inbox(&mut self, msg: InboxMsg) {
        let _ = self.to_uavs[msg.uav as usize].send(ToUav::Inbox(msg));
    }

    fn send_metrics(&mut self, msg: MissionMetricsMsg) {
        if let Some(t) = &mut self.targets {
            let states = t.states_ahead_of(msg.step);
            self.injected
                .extend(states.into_iter().map(Incoming::Targets));
        }
    }

    async fn recv(&mut self, until: Instant) -> Option<Incoming> {
        if let Some(m) = self.injected.pop_front() {
            return Some(m);
        }
        self.from_uavs
            .recv_timeout(until.saturating_duration_since(Instant::now()))
            .ok()
    }
}

/// Runs a mission with one thread per UAV. `die`: a UAV that stops answering after a step.
/// `hostile`: inject foreign, stale and malformed messages every step.
fn run(
    cfg: &MissionConfig,
    spec: PolicySpec,
    die: Option<(u16, u32)>,
    hostile: bool,
    deadline: Duration,
) -> Outcome {
    run_with(cfg, spec, die, hostile, deadline, false)
}

/// [`run`], with the targets from a separate simulation when `separate_targets`.
fn run_with(
    cfg: &MissionConfig,
    spec: PolicySpec,
    die: Option<(u16, u32)>,
    hostile: bool,
    deadline: Duration,
    separate_targets: bool,
) -> Outcome {
    let m = cfg.uavs as usize;
    let mut world = WorldRuntime::new(cfg.clone(), MISSION).unwrap();
    if separate_targets {
        world = world.with_external_targets();
    }
    let (to_world, from_uavs) = channel::<Incoming>();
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
                        let _ = out.send(Incoming::Tiles(tiles));
                    }
                    ToUav::Inbox(inbox) => {
                        let action = uav.on_inbox(inbox).expect("the world's inbox is valid");
                        let _ = out.send(Incoming::Action(action));
                    }
                }
            }
        }));
    }
    drop(to_world);
    let mut link = ChannelLink {
        to_uavs,
        from_uavs,
        hostile,
        injected: VecDeque::new(),
        targets: separate_targets.then(|| TargetSimRuntime::new(cfg, MISSION)),
    };
    futures::executor::block_on(drive(&mut world, &mut link, Pace::Lockstep { deadline }))
        .expect("the world simulates its own targets");
    drop(link);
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
        for separate_targets in [false, true] {
            let deadline = Duration::from_secs(30);
            let out = run_with(&cfg, spec, None, false, deadline, separate_targets);
            let how = if separate_targets {
                "separate"
            } else {
                "world's own"
            };
            assert_eq!(
                out.tracks, reference.tracks,
                "{spec}, {how} targets: tracks"
            );
            assert_eq!(
                out.metrics, reference.metrics,
                "{spec}, {how} targets: metrics"
            );
            assert!(out.counters.missed_actions.iter().all(|&n| n == 0));
            assert_eq!(out.counters.stale + out.counters.malformed, 0);
        }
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

#[test]
fn hostile_target_states_are_refused_and_counted() {
    let cfg = config();
    let mut world = WorldRuntime::new(cfg.clone(), MISSION)
        .unwrap()
        .with_external_targets();
    let mut sim = TargetSimRuntime::new(&cfg, MISSION);
    let states = sim.states_ahead_of(0);
    assert_eq!(states.len(), 32);
    let good = states[0].clone();
    let bad = |f: &dyn Fn(&mut argus_msgs::TargetStatesMsg)| {
        let mut m = good.clone();
        f(&mut m);
        m
    };
    for m in [
        bad(&|m| m.mission_id += 1), // foreign
        bad(&|m| m.step = 0),        // the current step: already past
        bad(&|m| m.step = 65),       // beyond the look-ahead
        bad(&|m| m.x[3] = f64::NAN), // off the grid
        bad(&|m| m.y.truncate(9)),   // wrong size
    ] {
        assert!(world.on_targets(m).is_err());
    }
    assert!(!world.targets_ready());
    world.on_targets(good.clone()).unwrap();
    assert!(world.on_targets(good).is_err(), "a duplicate is refused");
    assert!(world.targets_ready());
    let c = world.counters();
    assert_eq!((c.foreign, c.stale, c.malformed), (1, 3, 2));
}
