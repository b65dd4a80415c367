//! The protocol over in-process channels, one thread per UAV: it must reproduce the in-process
//! simulator exactly, relay only within range, survive a UAV that dies, and count hostile
//! messages without being affected by them.

use argus_auth::{Key, MissionKeys, Role};
use argus_core::{Cell, Episode, EpisodeMetrics, Mission, MissionConfig, PolicyFactory};
use argus_msgs::{InboxMsg, MapTilesMsg, MissionMetricsMsg, SensingMsg, UavActionMsg};
use argus_policies::PolicySpec;
use argus_runtime::{
    drive, replay, replay_with_rejoins, Counters, Delivery, Incoming, Missed, MissionReport, Pace,
    TargetSimRuntime, UavRuntime, WorldLink, WorldRuntime, FIRST_CONTACT, TARGET_LOOKAHEAD,
};
use std::collections::VecDeque;
use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::{RwLock, RwLockReadGuard, RwLockWriteGuard};
use std::thread;
use std::time::{Duration, Instant};

/// The real-time test runs alone (its phases are 25 ms of wall time); the others share.
static CORES: RwLock<()> = RwLock::new(());

fn shared_cores() -> RwLockReadGuard<'static, ()> {
    CORES.read().unwrap_or_else(|e| e.into_inner())
}

fn all_cores() -> RwLockWriteGuard<'static, ()> {
    CORES.write().unwrap_or_else(|e| e.into_inner())
}

enum ToUav {
    Sensing(SensingMsg),
    Inbox(InboxMsg),
}

struct Outcome {
    report: MissionReport,
    metrics: EpisodeMetrics,
    tracks: Vec<Vec<Cell>>,
    counters: Counters,
    deliveries: Vec<Delivery>,
}

const MISSION: u64 = 42;

/// The keys of the authenticated test missions.
fn mission_keys(cfg: &MissionConfig) -> MissionKeys {
    MissionKeys::derive(&Key::from_bytes([3; 32]), "channels", cfg.uavs as u16).unwrap()
}

/// The world's side of the channels. `hostile` (an authenticated mission): with every sensing
/// of UAV 0, queue a foreign message, a stale and a malformed one tagged under UAV 0's key,
/// three forged ones (bad tags, and one UAV speaking for another) and a replay of UAV 0's
/// tiles of the step before.
struct ChannelLink {
    to_uavs: Vec<Sender<ToUav>>,
    from_uavs: Receiver<Incoming>,
    hostile: Option<MissionKeys>,
    injected: VecDeque<Incoming>,
    /// UAV 0's last tiles, replayed.
    captured: Option<MapTilesMsg>,
    /// The last step whose sensing of UAV 0 carried the injections.
    injected_at: Option<u32>,
    /// A separate target simulation, fed by the metrics as `target_sim_node` is.
    targets: Option<TargetSimRuntime>,
    /// A UAV that has not matched the world's writers yet: what is sent to it before this
    /// instant is lost.
    late: Option<(u16, Instant)>,
    /// Another mission's traffic, more than the world gets through: a foreign message is
    /// always waiting.
    flood: bool,
}

impl ChannelLink {
    /// Whether `uav` is deaf still (it has not joined).
    fn deaf(&self, uav: u16) -> bool {
        self.late
            .is_some_and(|(u, at)| u == uav && Instant::now() < at)
    }
}

impl WorldLink for ChannelLink {
    fn send_sensing(&mut self, msg: SensingMsg) {
        // Once per step: a resent sensing (a slow machine) is not injected again.
        let first = msg.uav == 0 && self.injected_at.replace(msg.step) != Some(msg.step);
        if let Some(keys) = self.hostile.as_ref().filter(|_| first) {
            let step = msg.step;
            let key = |i| keys.of(Role::Uav(i)).unwrap();
            let action = |uav, step, action, key: Option<&Key>| {
                let mut m = UavActionMsg {
                    mission_id: MISSION,
                    uav,
                    incarnation: 1,
                    step,
                    action,
                    auth: [0; 16],
                };
                if let Some(k) = key {
                    argus_msgs::seal(&mut m, k);
                }
                Incoming::Action(m)
            };
            self.injected.push_back(Incoming::Tiles(MapTilesMsg {
                mission_id: MISSION + 1,
                ..MapTilesMsg::default()
            }));
            self.injected
                .push_back(action(0, step + 7, 1, Some(key(0)))); // stale
            self.injected.push_back(action(0, step, 200, Some(key(0)))); // malformed
            self.injected.push_back(action(1, step, 1, None)); // forged: no tag
            self.injected.push_back(action(2, step, 1, Some(key(1)))); // UAV 1 speaking for 2
            self.injected.push_back(Incoming::Tiles(MapTilesMsg {
                mission_id: MISSION,
                from_uav: 3,
                incarnation: 1,
                step,
                version: u32::MAX,
                tile_ids: vec![0],
                tile_masks: vec![argus_core::maps::ALL_CELLS],
                stamps: vec![1; argus_core::maps::TILE_CELLS],
                ..MapTilesMsg::default()
            })); // forged: no tag
            if let Some(old) = self.captured.take() {
                self.injected.push_back(Incoming::Tiles(old)); // replayed
            }
        }
        if !self.deaf(msg.uav) {
            let _ = self.to_uavs[msg.uav as usize].send(ToUav::Sensing(msg));
        }
    }

    fn send_inbox(&mut self, msg: InboxMsg) {
        if !self.deaf(msg.uav) {
            let _ = self.to_uavs[msg.uav as usize].send(ToUav::Inbox(msg));
        }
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
        let m = match self.from_uavs.try_recv() {
            Ok(m) => Some(m),
            // A backlog of another mission's traffic: a message is always waiting.
            Err(_) if self.flood => {
                return Some(Incoming::Tiles(MapTilesMsg {
                    mission_id: MISSION + 7,
                    ..MapTilesMsg::default()
                }))
            }
            Err(_) => self
                .from_uavs
                .recv_timeout(until.saturating_duration_since(Instant::now()))
                .ok(),
        };
        if let (Some(Incoming::Tiles(t)), Some(_)) = (&m, &self.hostile) {
            if t.from_uav == 0 {
                self.captured = Some(t.clone());
            }
        }
        m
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
    run_with(cfg, spec, die, hostile, Pace::Lockstep { deadline }, false)
}

/// [`run`], with the targets from a separate simulation when `separate_targets`.
fn run_with(
    cfg: &MissionConfig,
    spec: PolicySpec,
    die: Option<(u16, u32)>,
    hostile: bool,
    pace: Pace,
    separate_targets: bool,
) -> Outcome {
    let setup = Setup {
        die,
        hostile,
        separate_targets,
        ..Setup::default()
    };
    run_setup(cfg, spec, pace, setup)
}

/// What a channel mission runs through.
#[derive(Default)]
struct Setup {
    /// A UAV that stops answering after a step.
    die: Option<(u16, u32)>,
    /// Inject foreign, stale and malformed messages every step.
    hostile: bool,
    /// The targets from a separate simulation.
    separate_targets: bool,
    /// A UAV that is deaf for this long after the start (it has not joined yet).
    late: Option<(u16, Duration)>,
    /// Another mission's traffic, more than the world gets through.
    flood: bool,
}

fn run_setup(cfg: &MissionConfig, spec: PolicySpec, pace: Pace, setup: Setup) -> Outcome {
    let Setup {
        die,
        hostile,
        separate_targets,
        late,
        flood,
    } = setup;
    let m = cfg.uavs as usize;
    let mut world = WorldRuntime::new(cfg.clone(), MISSION).unwrap();
    if separate_targets {
        world = world.with_external_targets();
    }
    let keys = hostile.then(|| mission_keys(cfg));
    if let Some(k) = &keys {
        world = world.with_keys(k.clone());
    }
    let (to_world, from_uavs) = channel::<Incoming>();
    let mut to_uavs = Vec::new();
    let mut handles = Vec::new();
    for id in 0..m as u16 {
        let (tx, rx) = channel::<ToUav>();
        to_uavs.push(tx);
        let out = to_world.clone();
        let policy = spec.build(cfg, id);
        let mut uav = UavRuntime::new(cfg.clone(), MISSION, id, 1, policy);
        if let Some(k) = &keys {
            uav = uav.with_key(k.of(Role::Uav(id)).unwrap().clone());
        }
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
        hostile: keys.clone(),
        injected: VecDeque::new(),
        captured: None,
        injected_at: None,
        targets: separate_targets.then(|| {
            let sim = TargetSimRuntime::new(cfg, MISSION);
            match &keys {
                Some(k) => sim.with_key(k.of(Role::TargetSim).unwrap().clone()),
                None => sim,
            }
        }),
        late: late.map(|(u, d)| (u, Instant::now() + d)),
        flood,
    };
    futures::executor::block_on(drive(&mut world, &mut link, pace, FIRST_CONTACT))
        .expect("the world simulates its own targets");
    drop(link);
    for h in handles {
        h.join().unwrap();
    }
    Outcome {
        report: world.report(),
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
    let _cores = shared_cores();
    let cfg = config();
    for spec in [
        PolicySpec::RandomIid,
        PolicySpec::Pamts,
        PolicySpec::ACmommt,
    ] {
        let reference = in_process(&cfg, spec);
        for separate_targets in [false, true] {
            let deadline = Duration::from_secs(30);
            let pace = Pace::Lockstep { deadline };
            let out = run_with(&cfg, spec, None, false, pace, separate_targets);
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
fn over_a_lossy_radio_the_protocol_reproduces_the_in_process_simulator() {
    let _cores = shared_cores();
    let cfg = MissionConfig {
        link_loss: 0.5,
        ..config()
    };
    let reference = in_process(&cfg, PolicySpec::Pamts);
    let clean = in_process(&config(), PolicySpec::Pamts);
    assert_ne!(
        reference.tracks, clean.tracks,
        "the loss changes the mission"
    );
    let pace = Pace::Lockstep {
        deadline: Duration::from_secs(30),
    };
    let out = run_with(&cfg, PolicySpec::Pamts, None, false, pace, false);
    assert_eq!(out.tracks, reference.tracks);
    assert_eq!(out.metrics, reference.metrics);
    // Deliveries went only over links that held: fewer than the pairs in range.
    let in_range: usize = out
        .tracks
        .iter()
        .map(|cells| {
            let n = cells.len();
            (0..n)
                .flat_map(|i| (0..n).map(move |j| (i, j)))
                .filter(|&(i, j)| i != j && cells[i].dist(cells[j]) < cfg.comm_range)
                .count()
        })
        .sum();
    assert!(
        out.deliveries.len() < in_range,
        "{} of {in_range}",
        out.deliveries.len()
    );
}

#[test]
fn tiles_only_travel_within_communication_range() {
    let _cores = shared_cores();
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

/// Runs `mission` on a thread of its own; panics if it has not ended within `limit` (a phase
/// that waits on the traffic instead of the clock never ends).
fn within(limit: Duration, mission: impl FnOnce() -> Outcome + Send + 'static) -> Outcome {
    let (done, ended) = channel();
    thread::spawn(move || {
        let _ = done.send(mission());
    });
    ended
        .recv_timeout(limit)
        .unwrap_or_else(|_| panic!("the mission did not end within {limit:?}"))
}

#[test]
fn a_dead_uav_does_not_stop_the_mission() {
    let _cores = shared_cores();
    let cfg = config();
    for flood in [false, true] {
        let setup = Setup {
            die: Some((2, 20)),
            flood,
            ..Setup::default()
        };
        let pace = Pace::Lockstep {
            deadline: Duration::from_millis(100),
        };
        let c = cfg.clone();
        let out = within(Duration::from_secs(120), move || {
            run_setup(&c, PolicySpec::Pamts, pace, setup)
        });
        assert_eq!(
            out.tracks.len(),
            cfg.steps as usize + 1,
            "the mission ran to the end (flood: {flood})"
        );
        // From step 21 on UAV 2 answers nothing: it stays put and every step counts as missed.
        assert!(out.counters.missed_actions[2] >= u64::from(cfg.steps) - 21);
        assert!(out.counters.missed_tiles[2] >= u64::from(cfg.steps) - 21);
        let frozen = &out.tracks[22][2];
        assert!(
            out.tracks[22..].iter().all(|t| &t[2] == frozen),
            "a dead UAV stays where it is"
        );
        assert_eq!(out.counters.foreign > 0, flood, "{:?}", out.counters);
    }
}

/// A UAV that has not matched the world's writers when the mission starts loses the first
/// sensing sent to it, while another mission's traffic keeps arriving: the world's resends,
/// on the clock, reach it once it has joined, and the mission is the in-process one.
#[test]
fn a_uav_that_joins_late_amid_another_missions_traffic_takes_part_from_the_first_step() {
    let _cores = shared_cores();
    let cfg = config();
    let reference = in_process(&cfg, PolicySpec::Pamts);
    let setup = Setup {
        late: Some((4, Duration::from_millis(300))),
        flood: true,
        ..Setup::default()
    };
    let pace = Pace::Lockstep {
        deadline: Duration::from_secs(30),
    };
    let c = cfg.clone();
    let out = within(Duration::from_secs(120), move || {
        run_setup(&c, PolicySpec::Pamts, pace, setup)
    });
    assert_eq!(out.tracks, reference.tracks);
    assert_eq!(out.metrics, reference.metrics);
    let c = &out.counters;
    assert!(c.missed_actions.iter().all(|&n| n == 0), "{c:?}");
    assert!(c.foreign > 0, "{c:?}");
}

#[test]
fn hostile_messages_are_counted_and_change_nothing() {
    let _cores = shared_cores();
    let cfg = config();
    let clean = in_process(&cfg, PolicySpec::Pamts);
    let out = run(&cfg, PolicySpec::Pamts, None, true, Duration::from_secs(30));
    assert_eq!(out.tracks, clean.tracks);
    assert_eq!(out.metrics, clean.metrics);
    let steps = u64::from(cfg.steps) + 1;
    let c = &out.counters;
    assert_eq!(c.foreign, steps);
    assert_eq!(c.stale, steps);
    assert_eq!(c.malformed, steps);
    assert_eq!(c.forged, 3 * steps, "{c:?}");
    // Every replay (all steps but the first) is late; on a slow machine a resent request
    // adds repeats (duplicate, or late when they come after their step).
    assert!(c.late >= steps - 1, "every replay is late: {c:?}");
    assert_eq!(c.impostor, 0, "{c:?}");
}

#[test]
fn an_authenticated_mission_with_separate_targets_equals_the_in_process_run() {
    let _cores = shared_cores();
    let cfg = config();
    let clean = in_process(&cfg, PolicySpec::Pamts);
    let pace = Pace::Lockstep {
        deadline: Duration::from_secs(30),
    };
    let out = run_with(&cfg, PolicySpec::Pamts, None, true, pace, true);
    assert_eq!(out.tracks, clean.tracks);
    assert_eq!(out.metrics, clean.metrics);
}

#[test]
fn a_uav_refuses_forged_sensing_inboxes_and_clocks() {
    let _cores = shared_cores();
    let cfg = config();
    let keys = mission_keys(&cfg);
    let mut world = WorldRuntime::new(cfg.clone(), MISSION)
        .unwrap()
        .with_keys(keys.clone());
    let k1 = keys.of(Role::Uav(1)).unwrap().clone();
    let mut uav = UavRuntime::new(cfg.clone(), MISSION, 1, 1, PolicySpec::Pamts.build(&cfg, 1))
        .with_key(k1.clone());
    let sensing = world.sensing().swap_remove(1);
    let mut forged = sensing.clone();
    forged.x = (forged.x + 1) % 50;
    let e = uav.on_sensing(forged).unwrap_err();
    assert!(e.to_string().contains("auth"), "{e}");
    // Tagged under another UAV's key: refused too.
    let mut other = sensing.clone();
    argus_msgs::seal(&mut other, keys.of(Role::Uav(2)).unwrap());
    assert!(uav.on_sensing(other).is_err());
    let tiles = uav.on_sensing(sensing).unwrap();
    world.on_tiles(tiles).unwrap();
    let inbox = world.relay_for(1);
    let mut bad = inbox.clone();
    bad.step += 1;
    assert!(uav.on_inbox(bad).is_err());
    let action = uav.on_inbox(inbox).unwrap();
    world.on_action(action).unwrap();
    assert_eq!(uav.counters().forged, 3, "{:?}", uav.counters());
    // The target simulation's clock.
    let sim =
        TargetSimRuntime::new(&cfg, MISSION).with_key(keys.of(Role::TargetSim).unwrap().clone());
    let tick = world.metrics_msg();
    assert_eq!(sim.clock(tick).unwrap(), 0);
    let mut end = tick;
    end.step = cfg.steps;
    assert!(sim.clock(end).is_err(), "a forged end of the mission");
}

#[test]
fn hostile_target_states_are_refused_and_counted() {
    let _cores = shared_cores();
    let cfg = config();
    let mut world = WorldRuntime::new(cfg.clone(), MISSION)
        .unwrap()
        .with_external_targets();
    let mut sim = TargetSimRuntime::new(&cfg, MISSION);
    let states = sim.states_ahead_of(0);
    assert_eq!(states.len() as u32, (TARGET_LOOKAHEAD / 2).min(cfg.steps));
    let good = states[0].clone();
    let bad = |f: &dyn Fn(&mut argus_msgs::TargetStatesMsg)| {
        let mut m = good.clone();
        f(&mut m);
        m
    };
    for m in [
        bad(&|m| m.mission_id += 1),             // foreign
        bad(&|m| m.step = 0),                    // the current step: already past
        bad(&|m| m.step = TARGET_LOOKAHEAD + 1), // beyond the look-ahead
        bad(&|m| m.x[3] = f64::NAN),             // off the grid
        bad(&|m| m.y.truncate(9)),               // wrong size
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

#[test]
fn a_dead_uav_in_real_time_costs_the_others_nothing() {
    let _cores = all_cores();
    let cfg = config();
    let pace = Pace::RealTime {
        period: Duration::from_millis(50),
    };
    let out = run_with(&cfg, PolicySpec::Pamts, Some((2, 20)), false, pace, false);
    let c = &out.counters;
    for i in [0, 1, 3, 4] {
        assert_eq!(c.missed_actions[i], 0, "UAV {i} lost nothing: {c:?}");
    }
    assert_eq!(c.missed_actions[2], u64::from(cfg.steps) - 21, "{c:?}");
    assert!(out.report.misses.iter().all(|m| m.uav == 2 && m.step > 20));
    let reference = replay(&cfg, &PolicySpec::Pamts, &out.report.misses).unwrap();
    assert_eq!(out.tracks, reference.tracks);
    assert_eq!(out.metrics, reference.metrics);
}

#[test]
fn the_replay_of_no_misses_is_the_in_process_simulator() {
    let _cores = shared_cores();
    let cfg = config();
    let reference = in_process(&cfg, PolicySpec::Pamts);
    let r = replay(&cfg, &PolicySpec::Pamts, &[]).unwrap();
    assert_eq!(r.tracks, reference.tracks);
    assert_eq!(r.metrics, reference.metrics);
    assert!(r.complete);
}

/// Lockstep in one thread: UAV 2's process dies after step `die` and a new incarnation starts
/// at step `back`. From the rejoin on, its merged maps must equal those of a fresh agent
/// that, at every step, merges the whole maps of every peer in range (the full-map merge of
/// docs/model.md §3.5), cell by cell.
#[test]
fn a_restarted_uav_recovers_what_its_peers_hold() {
    let _cores = shared_cores();
    use argus_core::geometry::Footprint;
    use argus_core::{Agent, MapDelta, Sensing};
    use std::sync::Arc;
    let cfg = MissionConfig {
        steps: 120,
        seed: 5,
        comm_range: 30.0,
        ..MissionConfig::default()
    };
    let (die, back) = (30u32, 50u32);
    let spec = PolicySpec::Pamts;
    let mut world = WorldRuntime::new(cfg.clone(), MISSION).unwrap();
    let uav =
        |id: u16, inc: u64| UavRuntime::new(cfg.clone(), MISSION, id, inc, spec.build(&cfg, id));
    let mut uavs: Vec<UavRuntime> = (0..cfg.uavs as u16).map(|i| uav(i, 1)).collect();
    let fp = Arc::new(Footprint::of(&cfg));
    let mut reference: Option<Agent> = None;
    let mut contacts = 0;
    let mut sensing = Sensing::default();
    let mut full = MapDelta::default();
    loop {
        let t = world.step();
        if t == back {
            uavs[2] = uav(2, 2);
            reference = Some(Agent::new(Arc::new(cfg.clone()), fp.clone(), 2));
        }
        let gone = t > die && t < back;
        for (msg, u) in world.sensing().into_iter().zip(&mut uavs) {
            if gone && msg.uav == 2 {
                continue;
            }
            let tiles = u.on_sensing(msg).unwrap();
            world.on_tiles(tiles).unwrap();
        }
        let inboxes: Vec<_> = (0..cfg.uavs as u16).map(|r| world.relay_for(r)).collect();
        if let Some(r) = &mut reference {
            world.world().sensing(2, &mut sensing);
            r.sense(&sensing);
            for (s, peer) in uavs.iter().enumerate() {
                if s != 2 && world.world().in_range(2, s) {
                    peer.agent()
                        .knowledge()
                        .delta_since(s as u16, 0, t, &mut full);
                    r.merge_trusted(&full);
                    contacts += 1;
                }
            }
        }
        for (inbox, u) in inboxes.into_iter().zip(&mut uavs) {
            if gone && inbox.uav == 2 {
                continue;
            }
            let action = u.on_inbox(inbox).unwrap();
            if !world.is_done() {
                world.on_action(action).unwrap();
            }
        }
        if let Some(r) = &reference {
            let got = uavs[2].agent().knowledge();
            let want = r.knowledge();
            assert_eq!(got.cells(), want.cells(), "step {t}: MC cell by cell");
            let live = |k: &argus_core::Knowledge| {
                let mut u: Vec<_> = k.uavs().live(t).collect();
                let mut g: Vec<_> = k.targets().live(t).collect();
                u.sort_by_key(|s| (s.id, s.step));
                g.sort_by_key(|s| (s.id, s.step));
                (u, g)
            };
            assert_eq!(live(got), live(want), "step {t}: MU and MT");
        }
        if world.is_done() {
            break;
        }
        world.advance();
    }
    assert!(
        contacts > 10,
        "the scenario must bring the newcomer peers: {contacts}"
    );
    let report = world.report();
    assert_eq!(report.counters.rejoins[2], 1);
    assert_eq!(report.rejoins[0].step, back);
    assert!(report.rejoins[0].first_tiles, "{:?}", report.rejoins);
    // The replay with a new process for UAV 2 from the rejoin is the run.
    let reference = replay_with_rejoins(&cfg, &spec, &report.misses, &report.rejoins).unwrap();
    assert_eq!(report.tracks, reference.tracks);
    assert_eq!(report.metrics, reference.metrics);
    let without = replay(&cfg, &spec, &report.misses).unwrap();
    assert_ne!(without.tracks, report.tracks, "the new process must matter");
    assert!(report
        .misses
        .iter()
        .all(|m| m.uav == 2 && m.step > die && m.step < back));
    assert!(report.misses.iter().any(|m| m.what == Missed::Action));
}

#[test]
fn a_second_live_process_for_a_taken_id_is_refused() {
    let _cores = shared_cores();
    let cfg = config();
    let mut world = WorldRuntime::new(cfg.clone(), MISSION).unwrap();
    let mut a = UavRuntime::new(cfg.clone(), MISSION, 1, 1, PolicySpec::Pamts.build(&cfg, 1));
    let mut b = UavRuntime::new(cfg.clone(), MISSION, 1, 2, PolicySpec::Pamts.build(&cfg, 1));
    let sensing = world.sensing().swap_remove(1);
    world
        .on_tiles(a.on_sensing(sensing.clone()).unwrap())
        .unwrap();
    assert!(world
        .on_tiles(b.on_sensing(sensing.clone()).unwrap())
        .is_err());
    assert_eq!(world.counters().impostor, 1);
    // A repeat of the same tiles is a duplicate, not a second delivery.
    world.on_tiles(a.on_sensing(sensing).unwrap()).unwrap();
    assert_eq!(world.counters().duplicate, 1);
    assert_eq!(
        a.counters().duplicate,
        1,
        "the UAV answered the repeated sensing from cache"
    );
}

#[test]
fn below_the_sensing_range_the_distributed_maps_equal_the_in_process_maps_step_by_step() {
    let _cores = shared_cores();
    // d_c = 2 < d_s = 5: MU takes UAVs from the FOV as well as from range (`mu_from_fov`);
    // the wire carries both lists, so every UAV process must hold the in-process agent's maps.
    let cfg = MissionConfig {
        steps: 80,
        seed: 8,
        uavs: 8,
        comm_range: 2.0,
        ..MissionConfig::default()
    };
    let spec = PolicySpec::Pamts;
    let mut mission = Mission::new(cfg.clone()).unwrap();
    let mut policies: Vec<_> = (0..cfg.uavs as u16).map(|i| spec.build(&cfg, i)).collect();
    let mut actions = vec![argus_core::Action::STAY; cfg.uavs as usize];
    let mut world = WorldRuntime::new(cfg.clone(), MISSION).unwrap();
    let mut uavs: Vec<UavRuntime> = (0..cfg.uavs as u16)
        .map(|i| UavRuntime::new(cfg.clone(), MISSION, i, 1, spec.build(&cfg, i)))
        .collect();
    let mut fov_only = 0;
    loop {
        let t = world.step();
        for (msg, u) in world.sensing().into_iter().zip(&mut uavs) {
            fov_only += msg.uavs_in_fov.len() - msg.uavs_in_range.len();
            let tiles = u.on_sensing(msg).unwrap();
            world.on_tiles(tiles).unwrap();
        }
        let inboxes: Vec<_> = (0..cfg.uavs as u16).map(|r| world.relay_for(r)).collect();
        let mut moves = vec![];
        for (inbox, u) in inboxes.into_iter().zip(&mut uavs) {
            moves.push(u.on_inbox(inbox).unwrap());
        }
        for (u, a) in uavs.iter().zip(mission.agents()) {
            assert_eq!(u.agent().knowledge(), a.knowledge(), "step {t}");
        }
        if world.is_done() {
            break;
        }
        for m in moves {
            world.on_action(m).unwrap();
        }
        world.advance();
        mission.act(&mut policies, &mut actions);
        mission.step(&actions);
    }
    assert!(mission.is_done());
    assert!(
        fov_only > 10,
        "UAVs must meet in a FOV out of range ({fov_only})"
    );
}

/// One thread, the world waiting for nobody: UAV 1 takes the next sensing before the inboxes
/// of `skipped` steps (so it neither merges nor acts there), and UAV 3 never gets the
/// sensings of `unsensed` steps. Each tells of it with its next tiles, and the world records
/// it; the replay of the recorded misses is the run.
#[test]
fn a_uav_that_did_not_take_a_sensing_or_an_inbox_is_replayed_as_it_ran() {
    let _cores = shared_cores();
    let cfg = MissionConfig {
        steps: 120,
        seed: 3,
        ..MissionConfig::default()
    };
    let spec = PolicySpec::Pamts;
    let skipped = [10u32, 11, 40, 41, 42, 70];
    let unsensed = [20u32, 21, 55];
    let mut world = WorldRuntime::new(cfg.clone(), MISSION).unwrap();
    let mut uavs: Vec<UavRuntime> = (0..cfg.uavs as u16)
        .map(|i| UavRuntime::new(cfg.clone(), MISSION, i, 1, spec.build(&cfg, i)))
        .collect();
    loop {
        let t = world.step();
        for (msg, u) in world.sensing().into_iter().zip(&mut uavs) {
            if msg.uav == 3 && unsensed.contains(&t) {
                continue;
            }
            world.on_tiles(u.on_sensing(msg).unwrap()).unwrap();
        }
        let inboxes: Vec<_> = (0..cfg.uavs as u16).map(|r| world.relay_for(r)).collect();
        for (inbox, u) in inboxes.into_iter().zip(&mut uavs) {
            let id = inbox.uav;
            if id == 1 && skipped.contains(&t) {
                continue;
            }
            match u.on_inbox(inbox) {
                Ok(action) if !world.is_done() => world.on_action(action).unwrap(),
                Ok(_) => {}
                // A UAV that did not sense this step refuses its inbox (as its node does).
                Err(e) => assert!(id == 3 && unsensed.contains(&t), "{e}"),
            }
        }
        if world.is_done() {
            break;
        }
        world.advance();
    }
    let report = world.report();
    let told = |uav: u16, what: Missed| -> Vec<u32> {
        let mut v: Vec<_> = report
            .misses
            .iter()
            .filter(|m| m.uav == uav && m.what == what)
            .map(|m| m.step)
            .collect();
        v.sort();
        v
    };
    assert_eq!(told(1, Missed::Inbox), skipped);
    assert_eq!(told(3, Missed::Sensing), unsensed);
    assert_eq!(told(1, Missed::Action), skipped);
    assert!(report
        .misses
        .iter()
        .all(|m| (m.uav == 1 || m.uav == 3) && m.what != Missed::TilesLate));
    let reference = replay(&cfg, &spec, &report.misses).unwrap();
    assert_eq!(report.tracks, reference.tracks);
    assert_eq!(report.metrics, reference.metrics);
    // Without those accounts the replay is another run: the record is what makes it equal.
    let untold: Vec<_> = report
        .misses
        .iter()
        .copied()
        .filter(|m| !matches!(m.what, Missed::Inbox | Missed::Sensing))
        .collect();
    assert_ne!(replay(&cfg, &spec, &untold).unwrap().tracks, report.tracks);
}

/// An account a UAV cannot have given is refused and counted, and takes no effect.
#[test]
fn an_impossible_account_of_unsensed_steps_is_refused() {
    let _cores = shared_cores();
    let cfg = config();
    let mut world = WorldRuntime::new(cfg.clone(), MISSION).unwrap();
    let mut uav = UavRuntime::new(cfg.clone(), MISSION, 0, 1, PolicySpec::Pamts.build(&cfg, 0));
    let good = uav.on_sensing(world.sensing().swap_remove(0)).unwrap();
    assert_eq!((good.unsensed_steps, good.inbox_skipped), (0, false));
    for bad in [
        MapTilesMsg {
            unsensed_steps: 1,
            ..good.clone()
        },
        MapTilesMsg {
            inbox_skipped: true,
            ..good.clone()
        },
    ] {
        let e = world.on_tiles(bad).unwrap_err().to_string();
        assert!(
            e.contains("unsensed_steps") || e.contains("inbox_skipped"),
            "{e}"
        );
    }
    assert_eq!(world.counters().malformed, 2);
    world.on_tiles(good).unwrap();
    assert!(world.report().misses.is_empty());
}
