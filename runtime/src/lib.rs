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

use argus_core::geometry::Footprint;
use argus_core::relay::Relay;
use argus_core::{
    Action, Agent, Cell, EpisodeMetrics, Grid, MapDelta, MissionConfig, Policy, Sensing, World,
};
use argus_msgs::{MapTilesMsg, SensingMsg, UavActionMsg, WireContext, WireError};
use serde::Serialize;
use std::sync::Arc;

/// What the world has refused or missed, by reason.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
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
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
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
}

/// The world node's state: truth, clock, relay, and what it has received this step.
pub struct WorldRuntime {
    config: Arc<MissionConfig>,
    ctx: WireContext,
    world: World,
    relay: Relay,
    tiles_in: Vec<bool>,
    actions: Vec<Option<Action>>,
    counters: Counters,
    deliveries: Vec<Delivery>,
    tracks: Vec<Vec<Cell>>,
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
        let result = msg.into_delta(&self.ctx, step).and_then(|d| {
            if d.step != step {
                return Err(WireError::Field {
                    field: "step",
                    value: d.step.to_string(),
                    allowed: format!("the current step {step}"),
                });
            }
            self.relay.accept(&d, step)?;
            self.tiles_in[d.from as usize] = true;
            Ok(())
        });
        if let Err(e) = &result {
            self.counters.refused(e);
        }
        result
    }

    /// Whether every UAV's tiles of this step have arrived.
    pub fn all_tiles_in(&self) -> bool {
        self.tiles_in.iter().all(|&x| x)
    }

    /// Phase 3: what `receiver` gets from each peer in range (strictly closer than d_c).
    /// UAVs whose tiles are missing are counted once per step here.
    pub fn relay_for(&mut self, receiver: u16) -> Vec<MapTilesMsg> {
        let r = receiver as usize;
        if r == 0 {
            for (i, seen) in self.tiles_in.iter().enumerate() {
                self.counters.missed_tiles[i] += u64::from(!seen);
            }
        }
        let step = self.world.step();
        let mut out = Vec::new();
        for s in 0..self.config.uavs as usize {
            if self.world.in_range(r, s) {
                self.relay.deliver(r, s, &mut self.delta);
                let cells = self.world.uav_cells();
                self.deliveries.push(Delivery {
                    step,
                    receiver,
                    sender: s as u16,
                    distance: cells[r].dist(cells[s]),
                    tiles: self.delta.tile_ids.len(),
                });
                out.push(MapTilesMsg::from_delta(self.ctx.mission_id, &self.delta));
            }
        }
        out
    }

    /// Phase 4: a UAV's action for the next step.
    pub fn on_action(&mut self, msg: UavActionMsg) -> Result<(), WireError> {
        let result = msg
            .into_action(&self.ctx, self.world.step())
            .map(|(uav, a)| self.actions[uav as usize] = Some(a));
        if let Err(e) = &result {
            self.counters.refused(e);
        }
        result
    }

    /// Whether every UAV's action has arrived.
    pub fn all_actions_in(&self) -> bool {
        self.actions.iter().all(Option::is_some)
    }

    /// Advances the world; a missing action counts and keeps the UAV in place.
    pub fn advance(&mut self) {
        let actions: Vec<Action> = self
            .actions
            .iter()
            .enumerate()
            .map(|(i, a)| {
                self.counters.missed_actions[i] += u64::from(a.is_none());
                a.unwrap_or(Action::STAY)
            })
            .collect();
        self.world.advance(&actions);
        self.tracks.push(self.world.uav_cells().to_vec());
        self.actions.fill(None);
        self.tiles_in.fill(false);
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

    /// Phases 1-2: takes this step's sensing and answers with its tiles.
    pub fn on_sensing(&mut self, msg: SensingMsg) -> Result<MapTilesMsg, WireError> {
        let s = msg
            .into_sensing(&self.ctx, self.agent.id())
            .inspect_err(|e| self.counters.refused(e))?;
        self.agent.sense(&s);
        self.agent.publish(&mut self.delta);
        Ok(MapTilesMsg::from_delta(self.ctx.mission_id, &self.delta))
    }

    /// Phases 3-4: merges what the relay sent (refused deltas are counted and skipped) and
    /// answers with the action for the next step.
    pub fn on_inbox(&mut self, inbox: Vec<MapTilesMsg>) -> UavActionMsg {
        let now = self.agent.step();
        for msg in inbox {
            match msg.into_delta(&self.ctx, now) {
                Ok(d) => self.agent.merge_trusted(&d),
                Err(e) => self.counters.refused(&e),
            }
        }
        let action = self.agent.act(self.policy.as_mut());
        UavActionMsg {
            mission_id: self.ctx.mission_id,
            uav: self.agent.id(),
            step: now,
            action: action.index() as u8,
        }
    }
}
