//! The distributed runtime's protocol, independent of the transport: what `world_node` and
//! each `uav_node` do with the wire messages of `argus_msgs`, step by step, in lockstep.
//!
//! One step `t` (docs/model.md §2) exchanges, in this order:
//! 1. world -> each UAV: its [`SensingMsg`] of step `t`;
//! 2. each UAV -> world: its [`MapTilesMsg`] (what changed in its maps since its last publish);
//! 3. world -> each UAV: the tiles it has not yet received from each peer in range (the relay);
//! 4. each UAV -> world: its [`UavActionMsg`] for step `t + 1`.
//!
//! The world then advances. A UAV whose action is missing when the world advances stays where
//! it is and is counted. Every incoming message is validated ([`argus_msgs::WireContext`]); a
//! refused one is counted by reason and dropped, and the node goes on. The ROS 2 nodes are thin
//! adapters that move these messages over DDS topics; this crate's tests run the same
//! protocol over in-process channels and check that it reproduces the in-process simulator
//! exactly.

mod driver;
mod replay;
mod targets;

pub use driver::{drive, drive_observed, Incoming, MissionError, Pace, WorldLink, FIRST_CONTACT};
pub use replay::{replay, replay_with_rejoins};
pub use targets::TargetSimRuntime;

use argus_auth::{Key, MissionKeys, Role};
use argus_core::geometry::Footprint;
use argus_core::relay::Relay;
use argus_core::{
    Action, Agent, Cell, EpisodeMetrics, Grid, MapDelta, MissionConfig, Policy, Sensing, World,
};
use argus_msgs::{
    Authenticated, InboxMsg, MapTilesMsg, MissionMetricsMsg, SensingMsg, TargetStatesMsg,
    UavActionMsg, WireContext, WireError,
};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::sync::Arc;

/// How far ahead of the world a target simulation may publish (steps); states further ahead
/// are refused. It publishes up to half of it ahead, so that a lost sample of its reliable
/// topic, repaired at the writer's next heartbeat (100 ms), does not hold up the world even at
/// 2000 steps/s.
pub const TARGET_LOOKAHEAD: u32 = 512;

/// What the world has refused or missed, by reason.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Counters {
    /// Messages of another mission.
    pub foreign: u64,
    /// Messages of this mission whose tag does not verify under the key of the node they
    /// claim to be from (forged, or sent by a node speaking for another): refused.
    #[serde(default)]
    pub forged: u64,
    /// Messages of a step other than the current one (and not [`Counters::late`]).
    pub stale: u64,
    /// Answers of a UAV that arrived after the world had moved past their step (a slow
    /// answer, or a repeat of one that was resent): dropped.
    #[serde(default)]
    pub late: u64,
    /// Messages that failed any other check.
    pub malformed: u64,
    /// Repeats of a message already taken this step (resent, or duplicated by the network):
    /// ignored.
    #[serde(default)]
    pub duplicate: u64,
    /// Messages of a second live process claiming a UAV id that is taken (its first process
    /// not known dead), or of an incarnation that was replaced.
    #[serde(default)]
    pub impostor: u64,
    /// Per UAV: steps at which its action was missing when the world advanced.
    pub missed_actions: Vec<u64>,
    /// Per UAV: steps at which its map tiles were missing when the world relayed.
    pub missed_tiles: Vec<u64>,
    /// Per UAV: how often a new incarnation (a restarted uav_node) took over its id.
    #[serde(default)]
    pub rejoins: Vec<u64>,
}

/// The error for a message of `uav` from `incarnation` while `known` holds its id.
fn impostor(uav: u16, incarnation: u64, known: u64) -> WireError {
    WireError::Field {
        field: "incarnation",
        value: format!("{incarnation} for UAV {uav}"),
        allowed: format!("{known}, the live process of that UAV"),
    }
}

impl Counters {
    /// [`Counters::refused`] for a UAV's answer sent at step `sent_at`, taken at `now`: a
    /// step error for a past step is late, not stale.
    fn refused_at(&mut self, e: &WireError, sent_at: u32, now: u32) {
        match e {
            WireError::Field { field: "step", .. } if sent_at < now => self.late += 1,
            _ => self.refused(e),
        }
    }

    fn refused(&mut self, e: &WireError) {
        match e {
            WireError::Field {
                field: "incarnation",
                ..
            } => self.impostor += 1,
            WireError::Field { field: "auth", .. } => self.forged += 1,
            WireError::Mission { .. } => self.foreign += 1,
            WireError::Field { field: "step", .. } => self.stale += 1,
            WireError::Delta(argus_core::maps::DeltaError::Future { .. }) => self.stale += 1,
            _ => self.malformed += 1,
        }
    }
}

/// One relayed delivery, for the record: `sender`'s tiles went to `receiver` at `step`, when
/// they were `distance` apart.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Delivery {
    /// The step.
    pub step: u32,
    /// Receiving UAV.
    pub receiver: u16,
    /// Sending UAV.
    pub sender: u16,
    /// Their distance (cells) at that step.
    pub distance: f64,
    /// Tiles delivered.
    pub tiles: usize,
    /// Payload bytes of the delivered delta ([`MapTilesMsg::payload_bytes`]).
    pub bytes: usize,
}

/// Which message of a UAV the world did without at a step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Missed {
    /// Its map tiles (phase 2): its peers got nothing new from it at that step.
    Tiles,
    /// Its map tiles arrived after the relay, before the world advanced: taken then, so its
    /// peers got them one step later (follows a [`Missed::Tiles`] of the same step).
    TilesLate,
    /// Its action (phase 4): it stayed in place.
    Action,
    /// Its sensing: the UAV never took it (it came after a later step's), so it sensed,
    /// published and merged nothing at that step. Told by the UAV with its next tiles.
    Sensing,
    /// Its inbox: the UAV sensed but never took its inbox (the next sensing came first), so
    /// it merged nothing and did not act at that step. Told by the UAV with its next tiles.
    Inbox,
}

/// One message the world did without: `uav`'s `what` at `step`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Miss {
    /// The step.
    pub step: u32,
    /// The UAV.
    pub uav: u16,
    /// Which message.
    pub what: Missed,
}

/// A restarted uav_node taking over its id: from `step`, `uav` is `incarnation`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Rejoin {
    /// The step of its first accepted tiles.
    pub step: u32,
    /// The UAV.
    pub uav: u16,
    /// The new incarnation.
    pub incarnation: u64,
    /// Whether those were the new process's first tiles (it had sensed nothing before
    /// `step`, as it told): then the replay starts a new process for `uav` at `step`.
    #[serde(default)]
    pub first_tiles: bool,
}

/// What the world node writes when a mission ends: its figures, its record and its counters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MissionReport {
    /// The mission's id.
    pub mission_id: u64,
    /// Its configuration.
    pub config: MissionConfig,
    /// Steps run.
    pub steps_run: u32,
    /// Whether the mission ran all its steps. A report written while it runs, or left by a
    /// crash, is not complete.
    #[serde(default)]
    pub complete: bool,
    /// The metrics over the steps run (eqs. 2-5 normalised by `steps_run`; the paper's final
    /// figures once complete).
    pub metrics: EpisodeMetrics,
    /// What was refused or missed.
    pub counters: Counters,
    /// `tracks[t][i]`: UAV `i`'s cell at step `t`.
    pub tracks: Vec<Vec<Cell>>,
    /// Every relayed delivery.
    pub deliveries: Vec<Delivery>,
    /// Every message the world did without, in the order it learnt of them (a UAV tells of a
    /// sensing or an inbox it did not take with its next tiles).
    #[serde(default)]
    pub misses: Vec<Miss>,
    /// Every restarted uav_node that took over its id.
    #[serde(default)]
    pub rejoins: Vec<Rejoin>,
    /// Payload bytes of the tiles every UAV published, summed over UAVs and steps.
    pub published_bytes: u64,
    /// Wall time of each step (sensing sent to world advanced), microseconds; filled by the
    /// node that drove the mission.
    #[serde(default)]
    pub step_us: Vec<u64>,
    /// Where each step's time went, microseconds: the sensing sent and the tiles collected;
    /// the relay made and the inboxes sent; the actions (and target states) collected; the
    /// world advanced ([`PhaseTimes`]).
    #[serde(default)]
    pub phase_us: Vec<PhaseTimes>,
}

impl MissionReport {
    /// The first step at which `tracks` (`tracks[t][i]`: UAV `i`'s cell at step `t`) differ
    /// from this report's, a step that one side lacks included; none if they are the same.
    pub fn first_step_apart(&self, tracks: &[Vec<Cell>]) -> Option<usize> {
        (0..self.tracks.len().max(tracks.len())).find(|&t| self.tracks.get(t) != tracks.get(t))
    }
}

/// One step's time by phase, microseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct PhaseTimes {
    /// Sensing sent, tiles collected (phases 1-2).
    pub tiles: u32,
    /// Relay computed, inboxes sent (phase 3).
    pub relay: u32,
    /// Actions and the next target states collected (phase 4).
    pub actions: u32,
    /// The world advanced: moves, targets, sensing, scores.
    pub advance: u32,
}

/// The world node's state: truth, clock, relay, and what it has received this step.
pub struct WorldRuntime {
    config: Arc<MissionConfig>,
    ctx: WireContext,
    /// The mission's credentials: messages are tagged and checked when set.
    keys: Option<MissionKeys>,
    world: World,
    relay: Relay,
    tiles_in: Vec<bool>,
    actions: Vec<Option<Action>>,
    /// UAVs that missed a deadline and have sent nothing valid since: not waited for.
    absent: Vec<bool>,
    /// Per UAV: the incarnation whose messages are taken (none before its first tiles).
    incarnation: Vec<Option<u64>>,
    /// Per UAV: the steps before this one are accounted for (what it told with its tiles of
    /// the sensings and inboxes it did not take is among the misses).
    accounted: Vec<u32>,
    misses: Vec<Miss>,
    rejoins: Vec<Rejoin>,
    /// Whether this step's inboxes have been made, and each one made.
    relayed: bool,
    inboxes: Vec<Option<InboxMsg>>,
    /// Target positions by step, when a separate target simulation provides them.
    external_targets: Option<BTreeMap<u32, Vec<(f64, f64)>>>,
    counters: Counters,
    deliveries: Vec<Delivery>,
    tracks: Vec<Vec<Cell>>,
    published_bytes: u64,
    sensing: Sensing,
    delta: MapDelta,
    phase_us: Vec<PhaseTimes>,
}

impl WorldRuntime {
    /// A mission with a validated configuration and an id that tags every message.
    pub fn new(config: MissionConfig, mission_id: u64) -> Result<Self, argus_core::ConfigError> {
        config.validate()?;
        let m = config.uavs as usize;
        let ctx = WireContext::new(mission_id, &config);
        let config = Arc::new(config);
        let world = World::new(config.clone(), Arc::new(Footprint::of(&config)));
        Ok(Self {
            relay: Relay::new(
                Grid::of(&config),
                m,
                config.targets as usize,
                config.sighting_window(),
            ),
            tracks: vec![world.uav_cells().to_vec()],
            world,
            ctx,
            keys: None,
            tiles_in: vec![false; m],
            actions: vec![None; m],
            absent: vec![false; m],
            incarnation: vec![None; m],
            accounted: vec![0; m],
            misses: Vec::new(),
            rejoins: Vec::new(),
            relayed: false,
            inboxes: vec![None; m],
            external_targets: None,
            published_bytes: 0,
            counters: Counters {
                missed_actions: vec![0; m],
                missed_tiles: vec![0; m],
                rejoins: vec![0; m],
                ..Counters::default()
            },
            deliveries: Vec::new(),
            config,
            sensing: Sensing::default(),
            delta: MapDelta::default(),
            phase_us: Vec::new(),
        })
    }

    /// Tags every message sent and checks the tag of every message received under the
    /// mission's credentials (docs/security.md). `keys` must hold this mission's UAVs.
    pub fn with_keys(mut self, keys: MissionKeys) -> Self {
        assert!(
            keys.of(Role::Uav(self.config.uavs as u16 - 1)).is_some(),
            "keys for every UAV"
        );
        self.keys = Some(keys);
        self
    }

    /// Checks the tag of a message that claims to come from `role`, when the mission is
    /// authenticated. Another mission's message, or one from an unknown UAV id, is left to
    /// the checks that follow (foreign, malformed).
    fn authenticate<M: Authenticated>(
        &mut self,
        msg: &mut M,
        mission: u64,
        role: Role,
    ) -> Result<(), WireError> {
        let Some(keys) = &self.keys else {
            return Ok(());
        };
        if mission != self.ctx.mission_id {
            return Ok(());
        }
        match keys.of(role) {
            Some(k) => argus_msgs::check(msg, k, &role.to_string()).inspect_err(|e| {
                self.counters.refused(e);
            }),
            None => Ok(()),
        }
    }

    fn seal<M: Authenticated>(&self, msg: &mut M, role: Role) {
        if let Some(k) = self.keys.as_ref().and_then(|k| k.of(role)) {
            argus_msgs::seal(msg, k);
        }
    }

    /// Takes the targets' positions from a separate simulation ([`WorldRuntime::on_targets`])
    /// instead of simulating them itself.
    pub fn with_external_targets(mut self) -> Self {
        self.external_targets = Some(BTreeMap::new());
        self
    }

    /// The mission configuration.
    pub fn config(&self) -> &MissionConfig {
        &self.config
    }

    /// The world's truth (read-only).
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The mission id.
    pub fn mission_id(&self) -> u64 {
        self.ctx.mission_id
    }

    /// The current step.
    pub fn step(&self) -> u32 {
        self.world.step()
    }

    /// Whether the mission has run all its steps.
    pub fn is_done(&self) -> bool {
        self.world.is_done()
    }

    /// Phase 1: every UAV's sensing for the current step.
    pub fn sensing(&mut self) -> Vec<SensingMsg> {
        (0..self.config.uavs as usize)
            .map(|i| {
                self.world.sensing(i, &mut self.sensing);
                let mut msg =
                    SensingMsg::from_sensing(self.ctx.mission_id, i as u16, &self.sensing);
                self.seal(&mut msg, Role::Uav(i as u16));
                msg
            })
            .collect()
    }

    /// Phase 2: a UAV's published tiles. Refused messages are counted and returned as errors;
    /// a repeat of tiles already taken this step is counted as a duplicate and ignored. Tiles
    /// of a new incarnation (a restarted uav_node) take over the UAV's id when its previous
    /// one is known dead (absent); the relay then sends it everything its peers hold.
    pub fn on_tiles(&mut self, mut msg: MapTilesMsg) -> Result<(), WireError> {
        let step = self.world.step();
        let bytes = msg.payload_bytes();
        let incarnation = msg.incarnation;
        let sent_at = msg.step;
        let (mission, whom) = (msg.mission_id, Role::Uav(msg.from_uav));
        self.authenticate(&mut msg, mission, whom)?;
        self.heard_from(msg.mission_id, msg.from_uav, incarnation, sent_at);
        let account = (msg.unsensed_steps, msg.inbox_skipped);
        let result = msg.into_delta(&self.ctx, step).and_then(|d| {
            self.take_account(&d, incarnation, account)?;
            self.ctx.current_step(d.step, step)?;
            let i = d.from as usize;
            match self.incarnation[i] {
                Some(known) if known == incarnation => {}
                None => self.incarnation[i] = Some(incarnation),
                Some(_) if self.absent[i] => {
                    self.incarnation[i] = Some(incarnation);
                    self.relay.forget_receiver(i);
                    self.counters.rejoins[i] += 1;
                    self.rejoins.push(Rejoin {
                        step,
                        uav: d.from,
                        incarnation,
                        first_tiles: account.0 == d.step,
                    });
                    self.tiles_in[i] = false;
                    self.actions[i] = None;
                    // The new process tells only of its own steps.
                    self.accounted[i] = self.accounted[i].max(step);
                    tracing::info!(
                        uav = d.from,
                        step,
                        incarnation,
                        "a restarted uav_node rejoined"
                    );
                }
                Some(known) => return Err(impostor(d.from, incarnation, known)),
            }
            if self.tiles_in[i] {
                self.counters.duplicate += 1;
                return Ok(());
            }
            self.relay.accept(&d, step)?;
            if self.relayed {
                self.misses.push(Miss {
                    step,
                    uav: d.from,
                    what: Missed::TilesLate,
                });
            }
            self.tiles_in[i] = true;
            self.absent[i] = false;
            self.published_bytes += bytes as u64;
            Ok(())
        });
        if let Err(e) = &result {
            self.counters.refused_at(e, sent_at, step);
        }
        result
    }

    /// Records what the current process of UAV `d.from` tells with its tiles of step
    /// `d.step` (late ones too): the sensings it did not take since its previous tiles
    /// (`unsensed`, the steps just before `d.step`), and whether it left the inbox of its
    /// previous sensing untaken, each step once. Another process's account is not taken.
    fn take_account(
        &mut self,
        d: &MapDelta,
        incarnation: u64,
        (unsensed, inbox_skipped): (u32, bool),
    ) -> Result<(), WireError> {
        let i = usize::from(d.from);
        let t = d.step;
        let bad = |field: &'static str, value: String, allowed: String| WireError::Field {
            field,
            value,
            allowed,
        };
        let first_unsensed = t.checked_sub(unsensed).ok_or_else(|| {
            bad(
                "unsensed_steps",
                unsensed.to_string(),
                format!("at most the step ({t})"),
            )
        })?;
        let previous = first_unsensed.checked_sub(1);
        if inbox_skipped && previous.is_none() {
            return Err(bad(
                "inbox_skipped",
                "true".to_owned(),
                format!("false: no sensing before step {t} after {unsensed} unsensed"),
            ));
        }
        if self.incarnation[i].is_some_and(|known| known != incarnation) {
            return Ok(());
        }
        let from = self.accounted[i];
        if t < from {
            return Ok(());
        }
        let uav = d.from;
        if let Some(p) = previous.filter(|&p| inbox_skipped && p >= from) {
            self.misses.push(Miss {
                step: p,
                uav,
                what: Missed::Inbox,
            });
        }
        for step in first_unsensed.max(from)..t {
            self.misses.push(Miss {
                step,
                uav,
                what: Missed::Sensing,
            });
        }
        self.accounted[i] = t;
        Ok(())
    }

    /// A late answer of this mission's live process for `uav` shows it is alive, only slow:
    /// it is waited for again from the next phase on (otherwise a UAV marked absent, whose
    /// answers come after the world has moved on, would never be waited for again).
    fn heard_from(&mut self, mission: u64, uav: u16, incarnation: u64, sent_at: u32) {
        let i = usize::from(uav);
        if mission == self.ctx.mission_id
            && sent_at < self.world.step()
            && i < self.absent.len()
            && self.incarnation[i] == Some(incarnation)
        {
            self.absent[i] = false;
        }
    }

    /// The UAVs whose tiles of this step have not arrived.
    pub fn tiles_missing(&self) -> impl Iterator<Item = u16> + '_ {
        (0..self.tiles_in.len() as u16).filter(|&i| !self.tiles_in[i as usize])
    }

    /// The UAVs whose action of this step has not arrived.
    pub fn actions_missing(&self) -> impl Iterator<Item = u16> + '_ {
        (0..self.actions.len() as u16).filter(|&i| self.actions[i as usize].is_none())
    }

    /// Whether the tiles of this step have arrived from every UAV not marked absent.
    pub fn all_tiles_in(&self) -> bool {
        self.tiles_in
            .iter()
            .zip(&self.absent)
            .all(|(&x, &a)| x || a)
    }

    /// Phase 3: what `receiver` gets from each peer in range (strictly closer than d_c).
    /// UAVs whose tiles are missing are counted once per step here, and marked absent. Made
    /// once per step: asked again (a driver that starts the step over after rebuilding its
    /// transport), it is the same inbox, so that the action that acknowledges it
    /// acknowledges what the UAV merged.
    pub fn relay_for(&mut self, receiver: u16) -> InboxMsg {
        let r = receiver as usize;
        if let Some(inbox) = &self.inboxes[r] {
            return inbox.clone();
        }
        let step = self.world.step();
        if !self.relayed {
            self.relayed = true;
            for (i, &seen) in self.tiles_in.iter().enumerate() {
                if !seen {
                    self.counters.missed_tiles[i] += 1;
                    self.absent[i] = true;
                    self.misses.push(Miss {
                        step,
                        uav: i as u16,
                        what: Missed::Tiles,
                    });
                }
            }
        }
        let mut out = Vec::new();
        self.relay.start_receiver(r);
        for s in 0..self.config.uavs as usize {
            if self.world.link(r, s) {
                self.relay.deliver(r, s, &mut self.delta);
                let cells = self.world.uav_cells();
                // A delta with nothing new for the receiver is recorded, not sent.
                let empty = self.delta.tile_ids.is_empty()
                    && self.delta.uav_sightings.is_empty()
                    && self.delta.target_sightings.is_empty();
                let msg = MapTilesMsg::from_delta(self.ctx.mission_id, &self.delta);
                self.deliveries.push(Delivery {
                    step,
                    receiver,
                    sender: s as u16,
                    distance: cells[r].dist(cells[s]),
                    tiles: self.delta.tile_ids.len(),
                    bytes: if empty { 0 } else { msg.payload_bytes() },
                });
                if !empty {
                    out.push(msg);
                }
            }
        }
        let mut inbox = InboxMsg {
            mission_id: self.ctx.mission_id,
            uav: receiver,
            step,
            deltas: out,
            auth: Default::default(),
        };
        self.seal(&mut inbox, Role::Uav(receiver));
        self.inboxes[r] = Some(inbox.clone());
        inbox
    }

    /// The inbox made for `receiver` at this step, if the relay has run.
    pub fn inbox(&self, receiver: u16) -> Option<&InboxMsg> {
        self.inboxes.get(usize::from(receiver))?.as_ref()
    }

    /// Phase 4: a UAV's action for the next step. It also acknowledges that step's inbox to
    /// the relay. A repeat is counted as a duplicate and ignored; an action of an incarnation
    /// other than the UAV's current one is refused.
    pub fn on_action(&mut self, mut msg: UavActionMsg) -> Result<(), WireError> {
        let incarnation = msg.incarnation;
        let sent_at = msg.step;
        let now = self.world.step();
        let (mission, whom) = (msg.mission_id, Role::Uav(msg.uav));
        self.authenticate(&mut msg, mission, whom)?;
        self.heard_from(msg.mission_id, msg.uav, incarnation, sent_at);
        let result = msg
            .into_action(&self.ctx, self.world.step())
            .and_then(|(uav, a)| {
                let i = uav as usize;
                match self.incarnation[i] {
                    Some(known) if known != incarnation => {
                        return Err(impostor(uav, incarnation, known))
                    }
                    None => self.incarnation[i] = Some(incarnation),
                    Some(_) => {}
                }
                if self.actions[i].is_some() {
                    self.counters.duplicate += 1;
                } else {
                    self.actions[i] = Some(a);
                    self.absent[i] = false;
                    self.relay.acknowledge(i);
                }
                Ok(())
            });
        if let Err(e) = &result {
            self.counters.refused_at(e, sent_at, now);
        }
        result
    }

    /// Whether the action of this step has arrived from every UAV not marked absent.
    pub fn all_actions_in(&self) -> bool {
        self.actions
            .iter()
            .zip(&self.absent)
            .all(|(x, &a)| x.is_some() || a)
    }

    /// A separate target simulation's positions for a coming step. Refused (and counted):
    /// another mission's, a step already passed or known, or more than
    /// [`TARGET_LOOKAHEAD`] steps ahead, and positions off the grid.
    pub fn on_targets(&mut self, mut msg: TargetStatesMsg) -> Result<(), WireError> {
        let (mission, whom) = (msg.mission_id, Role::TargetSim);
        self.authenticate(&mut msg, mission, whom)?;
        let now = self.world.step();
        let step = msg.step;
        let result = match &self.external_targets {
            None => Err(WireError::Field {
                field: "step",
                value: step.to_string(),
                allowed: "none: this world simulates its targets itself".to_owned(),
            }),
            Some(known)
                if step <= now || step > now + TARGET_LOOKAHEAD || known.contains_key(&step) =>
            {
                Err(WireError::Field {
                    field: "step",
                    value: step.to_string(),
                    allowed: format!(
                        "a step not yet known in {}..={}",
                        now + 1,
                        now + TARGET_LOOKAHEAD
                    ),
                })
            }
            Some(_) => msg.into_positions(&self.ctx, step),
        };
        match result {
            Ok(positions) => {
                if let Some(known) = &mut self.external_targets {
                    known.insert(step, positions);
                }
                Ok(())
            }
            Err(e) => {
                self.counters.refused(&e);
                Err(e)
            }
        }
    }

    /// Whether the world can advance as far as the targets go: it simulates them itself, or
    /// the next step's positions have arrived.
    pub fn targets_ready(&self) -> bool {
        self.external_targets
            .as_ref()
            .is_none_or(|k| k.contains_key(&(self.world.step() + 1)))
    }

    /// Advances the world; a missing action counts, keeps the UAV in place and marks it
    /// absent. With external targets, their positions for the next step must have arrived
    /// ([`WorldRuntime::targets_ready`]); otherwise nothing moves and `false` is returned.
    pub fn advance(&mut self) -> bool {
        let next = self.world.step() + 1;
        let positions = match &mut self.external_targets {
            None => None,
            Some(known) => match known.remove(&next) {
                Some(p) => Some(p),
                None => return false,
            },
        };
        // The mirrors learn the merges acknowledged at this step.
        self.relay.end_step(next - 1);
        let actions: Vec<Action> = self
            .actions
            .iter()
            .enumerate()
            .map(|(i, a)| {
                if a.is_none() {
                    self.counters.missed_actions[i] += 1;
                    self.absent[i] = true;
                    self.misses.push(Miss {
                        step: next - 1,
                        uav: i as u16,
                        what: Missed::Action,
                    });
                }
                a.unwrap_or(Action::STAY)
            })
            .collect();
        match positions {
            None => self.world.advance(&actions),
            Some(p) => self.world.advance_with_targets(&actions, &p),
        }
        self.tracks.push(self.world.uav_cells().to_vec());
        self.actions.fill(None);
        self.tiles_in.fill(false);
        self.relayed = false;
        self.inboxes.fill(None);
        true
    }

    /// The running figures after the current step (normalised by the steps so far), for the
    /// metrics topic.
    pub fn metrics_msg(&self) -> MissionMetricsMsg {
        let m = self.world.running_metrics();
        let mut msg = MissionMetricsMsg {
            mission_id: self.ctx.mission_id,
            step: self.world.step(),
            eta: m.eta,
            sigma: m.sigma,
            beta: m.beta,
            auth: Default::default(),
        };
        self.seal(&mut msg, Role::TargetSim);
        msg
    }

    /// Records where the step just run spent its time (the driver's measurement).
    pub fn record_phases(&mut self, t: PhaseTimes) {
        self.phase_us.push(t);
    }

    /// Counts a message the transport refused (as malformed).
    pub fn count_rejected(&mut self) {
        self.counters.malformed += 1;
    }

    /// Which UAVs are marked absent (missed a deadline, silent since).
    pub fn absent(&self) -> &[bool] {
        &self.absent
    }

    /// The report of the mission so far.
    pub fn report(&self) -> MissionReport {
        MissionReport {
            mission_id: self.ctx.mission_id,
            config: (*self.config).clone(),
            steps_run: self.world.step(),
            complete: self.world.is_done(),
            metrics: if self.world.is_done() {
                self.world.metrics()
            } else {
                self.world.running_metrics()
            },
            counters: self.counters.clone(),
            tracks: self.tracks.clone(),
            deliveries: self.deliveries.clone(),
            misses: self.misses.clone(),
            rejoins: self.rejoins.clone(),
            published_bytes: self.published_bytes,
            step_us: Vec::new(),
            phase_us: self.phase_us.clone(),
        }
    }

    /// The metrics so far (final once done).
    pub fn metrics(&self) -> EpisodeMetrics {
        self.world.metrics()
    }

    /// What was refused or missed.
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// Every relayed delivery so far.
    pub fn deliveries(&self) -> &[Delivery] {
        &self.deliveries
    }

    /// `tracks[t][i]`: UAV `i`'s cell at step `t`.
    pub fn tracks(&self) -> &[Vec<Cell>] {
        &self.tracks
    }
}

/// One UAV node's state: its agent (maps, stream) and its policy.
pub struct UavRuntime {
    ctx: WireContext,
    /// This UAV's mission key: messages are tagged and checked when set.
    key: Option<Key>,
    incarnation: u64,
    agent: Agent,
    policy: Box<dyn Policy>,
    delta: MapDelta,
    counters: Counters,
    /// The last sensing taken and the tiles it was answered with.
    tiles: Option<MapTilesMsg>,
    /// The last inbox taken and the action it was answered with.
    action: Option<UavActionMsg>,
}

impl UavRuntime {
    /// UAV `id` of a mission, run by the process `incarnation` (drawn at its start, so that
    /// a restarted process is told from its predecessor).
    pub fn new(
        config: MissionConfig,
        mission_id: u64,
        id: u16,
        incarnation: u64,
        policy: Box<dyn Policy>,
    ) -> Self {
        let ctx = WireContext::new(mission_id, &config);
        let config = Arc::new(config);
        let fp = Arc::new(Footprint::of(&config));
        Self {
            ctx,
            key: None,
            incarnation,
            agent: Agent::new(config, fp, id),
            policy,
            delta: MapDelta::default(),
            counters: Counters::default(),
            tiles: None,
            action: None,
        }
    }

    /// Tags what this UAV sends and checks the tag of what it receives under its mission
    /// key (docs/security.md).
    pub fn with_key(mut self, key: Key) -> Self {
        self.key = Some(key);
        self
    }

    /// Checks the tag of a message of this mission addressed to this UAV (others are left to
    /// the checks that follow).
    fn authenticate<M: Authenticated>(
        &mut self,
        msg: &mut M,
        mission: u64,
        uav: u16,
    ) -> Result<(), WireError> {
        match &self.key {
            Some(k) if mission == self.ctx.mission_id && uav == self.agent.id() => {
                let whom = Role::Uav(uav).to_string();
                argus_msgs::check(msg, k, &whom).inspect_err(|e| self.counters.refused(e))
            }
            _ => Ok(()),
        }
    }

    fn seal<M: Authenticated>(&self, msg: &mut M) {
        if let Some(k) = &self.key {
            argus_msgs::seal(msg, k);
        }
    }

    /// The agent.
    pub fn agent(&self) -> &Agent {
        &self.agent
    }

    /// This process's incarnation.
    pub fn incarnation(&self) -> u64 {
        self.incarnation
    }

    /// What this node refused.
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// Phases 1-2: takes this step's sensing and answers with its tiles. A repeat of the
    /// sensing last taken (the world resends what was not answered) gets the same tiles
    /// again; sensing of an earlier step is refused as stale.
    pub fn on_sensing(&mut self, mut msg: SensingMsg) -> Result<MapTilesMsg, WireError> {
        let (mission, whom) = (msg.mission_id, msg.uav);
        self.authenticate(&mut msg, mission, whom)?;
        let last = self.tiles.as_ref().map(|t| t.step);
        let s = msg
            .into_sensing(&self.ctx, self.agent.id())
            .inspect_err(|e| self.counters.refused(e))?;
        match (last, &self.tiles) {
            (Some(l), Some(t)) if s.step == l => {
                self.counters.duplicate += 1;
                return Ok(t.clone());
            }
            (Some(l), _) if s.step < l => {
                let e = WireError::Field {
                    field: "step",
                    value: s.step.to_string(),
                    allowed: format!("{l} or later (the last step sensed)"),
                };
                self.counters.refused(&e);
                return Err(e);
            }
            _ => {}
        }
        // What this process did since its previous tiles, for the world's record.
        let previous = self.tiles.as_ref().map(|t| t.step);
        let acted = self.action.map(|a| a.step);
        self.agent.sense(&s);
        self.agent.publish(&mut self.delta);
        let mut out = MapTilesMsg::from_delta(self.ctx.mission_id, &self.delta);
        out.incarnation = self.incarnation;
        out.unsensed_steps = previous.map_or(s.step, |p| s.step - p - 1);
        out.inbox_skipped = previous.is_some_and(|p| acted != Some(p));
        self.seal(&mut out);
        self.tiles = Some(out.clone());
        Ok(out)
    }

    /// Phases 3-4: merges what the relay sent (refused deltas are counted and skipped) and
    /// answers with the action for the next step. A repeat of the inbox last taken gets the
    /// same action again (merging and acting happen once per step). An inbox of another
    /// mission, UAV or step (or before any sensing) is refused whole.
    pub fn on_inbox(&mut self, mut inbox: InboxMsg) -> Result<UavActionMsg, WireError> {
        let (mission, whom) = (inbox.mission_id, inbox.uav);
        self.authenticate(&mut inbox, mission, whom)?;
        if let Some(a) = self.action.filter(|a| {
            a.step == inbox.step && inbox.mission_id == self.ctx.mission_id && inbox.uav == a.uav
        }) {
            self.counters.duplicate += 1;
            return Ok(a);
        }
        let now = self.agent.step();
        let deltas = match self.tiles {
            Some(_) => inbox.into_deltas(&self.ctx, self.agent.id(), now),
            None => Err(WireError::Field {
                field: "step",
                value: inbox.step.to_string(),
                allowed: "none before the first sensing".to_owned(),
            }),
        }
        .inspect_err(|e| self.counters.refused(e))?;
        for msg in deltas {
            match msg.into_delta(&self.ctx, now) {
                Ok(d) => self.agent.merge_trusted(&d),
                Err(e) => self.counters.refused(&e),
            }
        }
        let action = self.agent.act(self.policy.as_mut());
        let mut out = UavActionMsg {
            mission_id: self.ctx.mission_id,
            uav: self.agent.id(),
            incarnation: self.incarnation,
            step: now,
            action: action.index() as u8,
            auth: Default::default(),
        };
        self.seal(&mut out);
        self.action = Some(out);
        Ok(out)
    }
}
