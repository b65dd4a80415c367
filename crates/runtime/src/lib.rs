//! The distributed runtime's protocol, independent of the transport: what `world_node` and
//! each `uav_node` do with the wire messages of `argus_msgs`, step by step, in lockstep.
//!
//! One step `t` (spec §2) exchanges, in this order:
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
mod targets;

pub use driver::{drive, Incoming, MissionError, Pace, WorldLink};
pub use targets::TargetSimRuntime;

use argus_core::geometry::Footprint;
use argus_core::relay::Relay;
use argus_core::{
    Action, Agent, Cell, EpisodeMetrics, Grid, MapDelta, MissionConfig, Policy, Sensing, World,
};
use argus_msgs::{
    InboxMsg, MapTilesMsg, MissionMetricsMsg, SensingMsg, TargetStatesMsg, UavActionMsg,
    WireContext, WireError,
};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::sync::Arc;

/// How far ahead of the world a target simulation may publish (steps); states further ahead
/// are refused.
pub const TARGET_LOOKAHEAD: u32 = 64;

/// What the world has refused or missed, by reason.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Counters {
    /// Messages of another mission.
    pub foreign: u64,
    /// Messages of a step other than the current one.
    pub stale: u64,
    /// Messages that failed any other check.
    pub malformed: u64,
    /// Per UAV: steps at which its action was missing when the world advanced.
    pub missed_actions: Vec<u64>,
    /// Per UAV: steps at which its map tiles were missing when the world relayed.
    pub missed_tiles: Vec<u64>,
}

impl Counters {
    fn refused(&mut self, e: &WireError) {
        match e {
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

/// What the world node writes when a mission ends: its figures, its record and its counters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MissionReport {
    /// The mission's id.
    pub mission_id: u64,
    /// Its configuration.
    pub config: MissionConfig,
    /// Steps run.
    pub steps_run: u32,
    /// The metrics (final once the mission completed).
    pub metrics: EpisodeMetrics,
    /// What was refused or missed.
    pub counters: Counters,
    /// `tracks[t][i]`: UAV `i`'s cell at step `t`.
    pub tracks: Vec<Vec<Cell>>,
    /// Every relayed delivery.
    pub deliveries: Vec<Delivery>,
    /// Payload bytes of the tiles every UAV published, summed over UAVs and steps.
    pub published_bytes: u64,
    /// Wall time of each step (sensing sent to world advanced), microseconds; filled by the
    /// node that drove the mission.
    #[serde(default)]
    pub step_us: Vec<u64>,
}

/// The world node's state: truth, clock, relay, and what it has received this step.
pub struct WorldRuntime {
    config: Arc<MissionConfig>,
    ctx: WireContext,
    world: World,
    relay: Relay,
    tiles_in: Vec<bool>,
    actions: Vec<Option<Action>>,
    /// UAVs that missed a deadline and have sent nothing valid since: not waited for.
    absent: Vec<bool>,
    /// Target positions by step, when a separate target simulation provides them.
    external_targets: Option<BTreeMap<u32, Vec<(f64, f64)>>>,
    counters: Counters,
    deliveries: Vec<Delivery>,
    tracks: Vec<Vec<Cell>>,
    published_bytes: u64,
    sensing: Sensing,
    delta: MapDelta,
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
            tiles_in: vec![false; m],
            actions: vec![None; m],
            absent: vec![false; m],
            external_targets: None,
            published_bytes: 0,
            counters: Counters {
                missed_actions: vec![0; m],
                missed_tiles: vec![0; m],
                ..Counters::default()
            },
            deliveries: Vec::new(),
            config,
            sensing: Sensing::default(),
            delta: MapDelta::default(),
        })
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
                SensingMsg::from_sensing(self.ctx.mission_id, i as u16, &self.sensing)
            })
            .collect()
    }

    /// Phase 2: a UAV's published tiles. Refused messages are counted and returned as errors.
    pub fn on_tiles(&mut self, msg: MapTilesMsg) -> Result<(), WireError> {
        let step = self.world.step();
        let bytes = msg.payload_bytes();
        let result = msg.into_delta(&self.ctx, step).and_then(|d| {
            self.ctx.current_step(d.step, step)?;
            self.relay.accept(&d, step)?;
            self.tiles_in[d.from as usize] = true;
            self.absent[d.from as usize] = false;
            self.published_bytes += bytes as u64;
            Ok(())
        });
        if let Err(e) = &result {
            self.counters.refused(e);
        }
        result
    }

    /// Whether the tiles of this step have arrived from every UAV not marked absent.
    pub fn all_tiles_in(&self) -> bool {
        self.tiles_in
            .iter()
            .zip(&self.absent)
            .all(|(&x, &a)| x || a)
    }

    /// Phase 3: what `receiver` gets from each peer in range (strictly closer than d_c).
    /// UAVs whose tiles are missing are counted once per step here, and marked absent.
    pub fn relay_for(&mut self, receiver: u16) -> InboxMsg {
        let r = receiver as usize;
        if r == 0 {
            for (i, seen) in self.tiles_in.iter().enumerate() {
                self.counters.missed_tiles[i] += u64::from(!seen);
                self.absent[i] |= !seen;
            }
        }
        let step = self.world.step();
        let mut out = Vec::new();
        for s in 0..self.config.uavs as usize {
            if self.world.in_range(r, s) {
                self.relay.deliver(r, s, &mut self.delta);
                let cells = self.world.uav_cells();
                let msg = MapTilesMsg::from_delta(self.ctx.mission_id, &self.delta);
                self.deliveries.push(Delivery {
                    step,
                    receiver,
                    sender: s as u16,
                    distance: cells[r].dist(cells[s]),
                    tiles: self.delta.tile_ids.len(),
                    bytes: msg.payload_bytes(),
                });
                out.push(msg);
            }
        }
        InboxMsg {
            mission_id: self.ctx.mission_id,
            uav: receiver,
            step,
            deltas: out,
        }
    }

    /// Phase 4: a UAV's action for the next step.
    pub fn on_action(&mut self, msg: UavActionMsg) -> Result<(), WireError> {
        let result = msg
            .into_action(&self.ctx, self.world.step())
            .map(|(uav, a)| {
                self.actions[uav as usize] = Some(a);
                self.absent[uav as usize] = false;
            });
        if let Err(e) = &result {
            self.counters.refused(e);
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
    pub fn on_targets(&mut self, msg: TargetStatesMsg) -> Result<(), WireError> {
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
        let actions: Vec<Action> = self
            .actions
            .iter()
            .enumerate()
            .map(|(i, a)| {
                self.counters.missed_actions[i] += u64::from(a.is_none());
                self.absent[i] |= a.is_none();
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
        true
    }

    /// The running figures after the current step (normalised by the steps so far), for the
    /// metrics topic.
    pub fn metrics_msg(&self) -> MissionMetricsMsg {
        let m = self.world.running_metrics();
        MissionMetricsMsg {
            mission_id: self.ctx.mission_id,
            step: self.world.step(),
            eta: m.eta,
            sigma: m.sigma,
            beta: m.beta,
        }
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
            metrics: self.world.metrics(),
            counters: self.counters.clone(),
            tracks: self.tracks.clone(),
            deliveries: self.deliveries.clone(),
            published_bytes: self.published_bytes,
            step_us: Vec::new(),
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
    agent: Agent,
    policy: Box<dyn Policy>,
    delta: MapDelta,
    counters: Counters,
    sensed: Option<u32>,
}

impl UavRuntime {
    /// UAV `id` of a mission.
    pub fn new(config: MissionConfig, mission_id: u64, id: u16, policy: Box<dyn Policy>) -> Self {
        let ctx = WireContext::new(mission_id, &config);
        let config = Arc::new(config);
        let fp = Arc::new(Footprint::of(&config));
        Self {
            ctx,
            agent: Agent::new(config, fp, id),
            policy,
            delta: MapDelta::default(),
            counters: Counters::default(),
            sensed: None,
        }
    }

    /// The agent.
    pub fn agent(&self) -> &Agent {
        &self.agent
    }

    /// What this node refused.
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// Phases 1-2: takes this step's sensing and answers with its tiles. Sensing of a step
    /// not after the last one sensed is refused as stale.
    pub fn on_sensing(&mut self, msg: SensingMsg) -> Result<MapTilesMsg, WireError> {
        let s = msg
            .into_sensing(&self.ctx, self.agent.id())
            .and_then(|s| match self.sensed {
                Some(last) if s.step <= last => Err(WireError::Field {
                    field: "step",
                    value: s.step.to_string(),
                    allowed: format!("a step after the last one sensed ({last})"),
                }),
                _ => Ok(s),
            })
            .inspect_err(|e| self.counters.refused(e))?;
        self.sensed = Some(s.step);
        self.agent.sense(&s);
        self.agent.publish(&mut self.delta);
        Ok(MapTilesMsg::from_delta(self.ctx.mission_id, &self.delta))
    }

    /// Phases 3-4: merges what the relay sent (refused deltas are counted and skipped) and
    /// answers with the action for the next step. An inbox of another mission, UAV or step
    /// (or before any sensing) is refused whole.
    pub fn on_inbox(&mut self, inbox: InboxMsg) -> Result<UavActionMsg, WireError> {
        let now = self.agent.step();
        let deltas = match self.sensed {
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
        Ok(UavActionMsg {
            mission_id: self.ctx.mission_id,
            uav: self.agent.id(),
            step: now,
            action: action.index() as u8,
        })
    }
}
