//! Fuzzing of every wire decoder and of the receive path behind it (a proptest harness; the
//! scenario parser's is in `crates/args/tests/fuzz.rs`). Each target decodes arbitrary bytes
//! and mutations (flipped, cut and inserted bytes) of valid encodings as the DDS layer does
//! (CDR, little endian), and feeds whatever decodes into a world and a UAV of an
//! authenticated mission: nothing may panic, and no mutated message may be taken.
//!
//! CI runs a fixed seed and a bounded number of cases; for a longer run with fresh cases:
//! `PROPTEST_RNG_SEED=$RANDOM PROPTEST_CASES=100000 cargo test --release -p argus_runtime --test fuzz`.
//! What a run finds is fixed and its case kept in `proptest-regressions/fuzz.txt`.

use argus_auth::{Key, MissionKeys, Role};
use argus_core::MissionConfig;
use argus_core::PolicyFactory as _;
use argus_msgs::{
    InboxMsg, MapTilesMsg, MissionMetricsMsg, MissionSpecMsg, SensingMsg, TargetStatesMsg,
    UavActionMsg,
};
use argus_policies::PolicySpec;
use argus_runtime::{TargetSimRuntime, UavRuntime, WorldRuntime};
use byteorder::LittleEndian;
use proptest::prelude::*;
use proptest::test_runner::{Config, FileFailurePersistence, RngSeed};
use serde::{de::DeserializeOwned, Serialize};

const MISSION: u64 = 5;

fn config() -> Config {
    let mut c = Config::default();
    if std::env::var_os("PROPTEST_RNG_SEED").is_none() {
        c.rng_seed = RngSeed::Fixed(2026);
    }
    if std::env::var_os("PROPTEST_CASES").is_none() {
        c.cases = 3000;
    }
    c.failure_persistence = Some(Box::new(FileFailurePersistence::Direct(
        "proptest-regressions/fuzz.txt",
    )));
    c
}

/// A small authenticated mission: its world one step in, and UAV 1.
struct Mission {
    cfg: MissionConfig,
    keys: MissionKeys,
    world: WorldRuntime,
    uav: UavRuntime,
    /// Valid messages of each kind, to mutate.
    sensing: SensingMsg,
    tiles: MapTilesMsg,
    inbox: InboxMsg,
    action: UavActionMsg,
    targets: TargetStatesMsg,
    metrics: MissionMetricsMsg,
    spec: MissionSpecMsg,
}

fn mission() -> Mission {
    let cfg = MissionConfig {
        grid_length: 24,
        grid_width: 20,
        uavs: 3,
        targets: 4,
        steps: 20,
        comm_range: 30.0,
        ..MissionConfig::default()
    };
    let keys = MissionKeys::derive(&Key::from_bytes([9; 32]), "fuzz", 3).unwrap();
    let mut world = WorldRuntime::new(cfg.clone(), MISSION)
        .unwrap()
        .with_external_targets()
        .with_keys(keys.clone());
    let uav_of = |id: u16| {
        UavRuntime::new(
            cfg.clone(),
            MISSION,
            id,
            1,
            PolicySpec::Pamts.build(&cfg, id),
        )
        .with_key(keys.of(Role::Uav(id)).unwrap().clone())
    };
    let mut uavs: Vec<UavRuntime> = (0..3).map(uav_of).collect();
    let sensing = world.sensing();
    let mut tiles = Vec::new();
    for (u, s) in uavs.iter_mut().zip(&sensing) {
        let t = u.on_sensing(s.clone()).unwrap();
        world.on_tiles(t.clone()).unwrap();
        tiles.push(t);
    }
    let inbox = world.relay_for(1);
    let action = uavs[1].clone_inbox_answer(&inbox);
    let mut sim =
        TargetSimRuntime::new(&cfg, MISSION).with_key(keys.of(Role::TargetSim).unwrap().clone());
    let targets = sim.states_ahead_of(0).remove(0);
    let metrics = world.metrics_msg();
    let spec = MissionSpecMsg::new(MISSION, &keys, &cfg, 1);
    let uav = uavs.swap_remove(1);
    Mission {
        sensing: sensing[1].clone(),
        tiles: tiles[1].clone(),
        inbox,
        action,
        targets,
        metrics,
        spec,
        cfg,
        keys,
        world,
        uav,
    }
}

/// The UAV's answer to an inbox, from a copy of the UAV (so that the mission's UAV has not
/// yet taken it).
trait CloneAnswer {
    fn clone_inbox_answer(&mut self, inbox: &InboxMsg) -> UavActionMsg;
}

impl CloneAnswer for UavRuntime {
    fn clone_inbox_answer(&mut self, inbox: &InboxMsg) -> UavActionMsg {
        self.on_inbox(inbox.clone()).unwrap()
    }
}

fn encode<T: Serialize>(m: &T) -> Vec<u8> {
    cdr_encoding::to_vec::<_, LittleEndian>(m).unwrap()
}

fn decode<T: DeserializeOwned>(bytes: &[u8]) -> Option<T> {
    cdr_encoding::from_bytes::<T, LittleEndian>(bytes)
        .ok()
        .map(|(m, _)| m)
}

/// Bytes: arbitrary ones, or a valid encoding with a few edits.
#[derive(Clone, Debug)]
enum Edit {
    Flip(usize, u8),
    Cut(usize),
    Insert(usize, Vec<u8>),
}

fn edits() -> impl Strategy<Value = Vec<Edit>> {
    prop::collection::vec(
        prop_oneof![
            (any::<usize>(), 1..=255u8).prop_map(|(i, x)| Edit::Flip(i, x)),
            any::<usize>().prop_map(Edit::Cut),
            (any::<usize>(), prop::collection::vec(any::<u8>(), 1..8))
                .prop_map(|(i, b)| Edit::Insert(i, b)),
        ],
        1..4,
    )
}

fn mutate(mut bytes: Vec<u8>, edits: &[Edit]) -> Vec<u8> {
    for e in edits {
        if bytes.is_empty() {
            break;
        }
        match e {
            Edit::Flip(i, x) => {
                let i = i % bytes.len();
                bytes[i] ^= x;
            }
            Edit::Cut(i) => bytes.truncate(i % bytes.len()),
            Edit::Insert(i, b) => {
                let i = i % (bytes.len() + 1);
                bytes.splice(i..i, b.iter().copied());
            }
        }
    }
    bytes
}

/// Which message kind a case is about.
#[derive(Clone, Copy, Debug)]
enum Kind {
    Sensing,
    Tiles,
    Inbox,
    Action,
    Targets,
    Metrics,
    Spec,
}

fn kinds() -> impl Strategy<Value = Kind> {
    prop_oneof![
        Just(Kind::Sensing),
        Just(Kind::Tiles),
        Just(Kind::Inbox),
        Just(Kind::Action),
        Just(Kind::Targets),
        Just(Kind::Metrics),
        Just(Kind::Spec),
    ]
}

/// Feeds `bytes` as a message of `kind` to the mission; returns whether it was taken.
fn feed(m: &mut Mission, kind: Kind, bytes: &[u8]) -> bool {
    match kind {
        Kind::Sensing => decode::<SensingMsg>(bytes).is_some_and(|x| m.uav.on_sensing(x).is_ok()),
        Kind::Tiles => decode::<MapTilesMsg>(bytes).is_some_and(|x| m.world.on_tiles(x).is_ok()),
        Kind::Inbox => decode::<InboxMsg>(bytes).is_some_and(|x| {
            // The UAV takes an inbox only after that step's sensing.
            let _ = m.uav.on_sensing(m.sensing.clone());
            m.uav.on_inbox(x).is_ok()
        }),
        Kind::Action => decode::<UavActionMsg>(bytes).is_some_and(|x| m.world.on_action(x).is_ok()),
        Kind::Targets => {
            decode::<TargetStatesMsg>(bytes).is_some_and(|x| m.world.on_targets(x).is_ok())
        }
        Kind::Metrics => decode::<MissionMetricsMsg>(bytes).is_some_and(|x| {
            TargetSimRuntime::new(&m.cfg, MISSION)
                .with_key(m.keys.of(Role::TargetSim).unwrap().clone())
                .clock(x)
                .is_ok()
        }),
        Kind::Spec => decode::<MissionSpecMsg>(bytes).is_some_and(|mut x| {
            x.open("fuzz", Role::Uav(1), m.keys.of(Role::Uav(1)).unwrap())
                .is_ok()
        }),
    }
}

fn valid(m: &Mission, kind: Kind) -> Vec<u8> {
    match kind {
        Kind::Sensing => encode(&m.sensing),
        Kind::Tiles => encode(&m.tiles),
        Kind::Inbox => encode(&m.inbox),
        Kind::Action => encode(&m.action),
        Kind::Targets => encode(&m.targets),
        Kind::Metrics => encode(&m.metrics),
        Kind::Spec => encode(&m.spec),
    }
}

#[test]
fn the_valid_messages_are_taken() {
    for kind in [
        Kind::Sensing,
        Kind::Action,
        Kind::Targets,
        Kind::Metrics,
        Kind::Spec,
    ] {
        let mut m = mission();
        let bytes = valid(&m, kind);
        assert!(feed(&mut m, kind, &bytes), "{kind:?}");
    }
    // Tiles and inboxes were taken while the mission was built: a copy is a repeat.
    let mut m = mission();
    let tiles = valid(&m, Kind::Tiles);
    assert!(
        feed(&mut m, Kind::Tiles, &tiles),
        "a repeat of tiles is ignored, not refused"
    );
    assert_eq!(m.world.counters().duplicate, 1);
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn arbitrary_bytes_never_panic_and_are_never_taken(kind in kinds(), bytes in prop::collection::vec(any::<u8>(), 0..2048)) {
        let mut m = mission();
        prop_assert!(!feed(&mut m, kind, &bytes));
    }

    #[test]
    fn mutated_messages_never_panic_and_are_never_taken(kind in kinds(), edits in edits()) {
        let mut m = mission();
        let good = valid(&m, kind);
        let bad = mutate(good.clone(), &edits);
        // An edit that leaves the bytes as they were, or only changes what the decoder
        // ignores (trailing bytes, padding), may decode to the valid message itself.
        let same = decode_eq(kind, &good, &bad);
        let taken = feed(&mut m, kind, &bad);
        prop_assert!(!taken || same, "{kind:?}: a mutated message was taken");
    }
}

/// Whether `bad` decodes to the same message as `good`.
fn decode_eq(kind: Kind, good: &[u8], bad: &[u8]) -> bool {
    fn eq<T: DeserializeOwned + PartialEq>(a: &[u8], b: &[u8]) -> bool {
        matches!((decode::<T>(a), decode::<T>(b)), (Some(x), Some(y)) if x == y)
    }
    match kind {
        Kind::Sensing => eq::<SensingMsg>(good, bad),
        Kind::Tiles => eq::<MapTilesMsg>(good, bad),
        Kind::Inbox => eq::<InboxMsg>(good, bad),
        Kind::Action => eq::<UavActionMsg>(good, bad),
        Kind::Targets => eq::<TargetStatesMsg>(good, bad),
        Kind::Metrics => eq::<MissionMetricsMsg>(good, bad),
        // A spec carries one tag per node: UAV 1 checks its own, and another node's tag
        // changes nothing for it.
        Kind::Spec => {
            let own = |m: &MissionSpecMsg| {
                let slot = 16..32;
                (
                    m.mission_id,
                    m.mission.clone(),
                    m.config_json.clone(),
                    m.viz_every,
                    m.auth.get(slot).map(<[u8]>::to_vec),
                )
            };
            matches!((decode::<MissionSpecMsg>(good), decode::<MissionSpecMsg>(bad)),
                (Some(x), Some(y)) if own(&x) == own(&y))
        }
    }
}
