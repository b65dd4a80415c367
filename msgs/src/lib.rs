//! Wire types of the Argus runtime: serde mirrors of `msg/*.msg` (field order is the CDR
//! order), and conversions to and from the core's types that validate at the boundary.
//!
//! A message that fails validation is refused with a [`WireError`] naming the field; the
//! receiving node counts it, logs it and goes on.

use argus_auth::{Key, MissionKeys, Role, TAG_LEN};
use argus_core::geometry::{Action, Cell, Grid};
use argus_core::maps::{check_delta, DeltaError, MapDelta, Sighting, TileLayout};
use argus_core::{MissionConfig, Sensing};
use serde::{Deserialize, Serialize};

pub mod auth;
pub mod bounded;
pub mod std_types;
pub use auth::{check, seal, Authenticated};
pub use std_types::RosType;

/// `argus_msgs/msg/Sighting`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SightingMsg {
    /// UAV or target id.
    pub id: u16,
    /// Step of the sighting.
    pub step: u32,
    /// Cell x.
    pub x: i32,
    /// Cell y.
    pub y: i32,
}

/// `argus_msgs/msg/MapTiles`: a [`MapDelta`] on the wire.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct MapTilesMsg {
    /// Mission the delta belongs to.
    pub mission_id: u64,
    /// Sender.
    pub from_uav: u16,
    /// The sending process's incarnation (0 in relayed deltas).
    pub incarnation: u64,
    /// Step.
    pub step: u32,
    /// Sender's highest tile version.
    pub version: u32,
    /// Tile ids.
    #[serde(deserialize_with = "bounded::tiles")]
    pub tile_ids: Vec<u32>,
    /// Per tile: which of its `TILE_CELLS` (64) cells follow in `stamps` (bit i: cell i).
    #[serde(deserialize_with = "bounded::tiles")]
    pub tile_masks: Vec<u64>,
    /// The raw stamps of the selected cells, tile after tile.
    #[serde(deserialize_with = "bounded::stamps")]
    pub stamps: Vec<u16>,
    /// MU sightings.
    #[serde(deserialize_with = "bounded::sightings")]
    pub uav_sightings: Vec<SightingMsg>,
    /// MT sightings.
    #[serde(deserialize_with = "bounded::sightings")]
    pub target_sightings: Vec<SightingMsg>,
    /// Steps whose sensing the sender did not take since its previous tiles (0 in relayed
    /// deltas).
    pub unsensed_steps: u32,
    /// Whether the sender left the inbox of its previous sensing untaken: it merged nothing
    /// and did not act at that step (false in relayed deltas).
    pub inbox_skipped: bool,
    /// Its tag ([`auth`]; all zero in the deltas the world relays inside an inbox).
    pub auth: [u8; TAG_LEN],
}

/// `argus_msgs/msg/Sensing`.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SensingMsg {
    /// Mission.
    pub mission_id: u64,
    /// The sensing UAV.
    pub uav: u16,
    /// Step.
    pub step: u32,
    /// Own cell x.
    pub x: i32,
    /// Own cell y.
    pub y: i32,
    /// Targets in the FOV.
    #[serde(deserialize_with = "bounded::sightings")]
    pub targets: Vec<SightingMsg>,
    /// Other UAVs in the FOV.
    #[serde(deserialize_with = "bounded::sightings")]
    pub uavs_in_fov: Vec<SightingMsg>,
    /// Other UAVs in communication range.
    #[serde(deserialize_with = "bounded::sightings")]
    pub uavs_in_range: Vec<SightingMsg>,
    /// Its tag, under the key of the UAV it is for ([`auth`]).
    pub auth: [u8; TAG_LEN],
}

/// `argus_msgs/msg/UavAction`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct UavActionMsg {
    /// Mission.
    pub mission_id: u64,
    /// The acting UAV.
    pub uav: u16,
    /// The acting process's incarnation.
    pub incarnation: u64,
    /// The step whose observation chose the action.
    pub step: u32,
    /// Action index, 0..9.
    pub action: u8,
    /// Its tag, under the key of the acting UAV ([`auth`]).
    pub auth: [u8; TAG_LEN],
}

/// `argus_msgs/msg/TargetStates`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TargetStatesMsg {
    /// Mission.
    pub mission_id: u64,
    /// Step.
    pub step: u32,
    /// Positions along x, by target id.
    #[serde(deserialize_with = "bounded::targets")]
    pub x: Vec<f64>,
    /// Positions along y, by target id.
    #[serde(deserialize_with = "bounded::targets")]
    pub y: Vec<f64>,
    /// Its tag, under the key of target_sim_node ([`auth`]).
    pub auth: [u8; TAG_LEN],
}

/// `argus_msgs/msg/MissionMetrics`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MissionMetricsMsg {
    /// Mission.
    pub mission_id: u64,
    /// Step.
    pub step: u32,
    /// Running eta.
    pub eta: f64,
    /// Running sigma.
    pub sigma: f64,
    /// Running beta.
    pub beta: f64,
    /// Its tag, under the key of target_sim_node, the node that follows this clock ([`auth`]).
    pub auth: [u8; TAG_LEN],
}

/// `argus_msgs/msg/Inbox`: what the world relays to one UAV at one step.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct InboxMsg {
    /// Mission.
    pub mission_id: u64,
    /// The receiving UAV.
    pub uav: u16,
    /// Step.
    pub step: u32,
    /// One delta per peer in range.
    #[serde(deserialize_with = "bounded::peers")]
    pub deltas: Vec<MapTilesMsg>,
    /// Its tag, under the key of the receiving UAV ([`auth`]).
    pub auth: [u8; TAG_LEN],
}

/// `argus_msgs/msg/MissionSpec`: the mission every node runs.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct MissionSpecMsg {
    /// The mission's id, which tags every message.
    pub mission_id: u64,
    /// The mission's name, which every node is started with.
    pub mission: String,
    /// The [`MissionConfig`] as JSON.
    #[serde(deserialize_with = "bounded::config_json")]
    pub config_json: String,
    /// Visualization topics every this many steps (0: none).
    pub viz_every: u32,
    /// One tag per role ([`MissionKeys::all`] order: the UAVs by id, then target_sim_node).
    #[serde(deserialize_with = "bounded::tags")]
    pub auth: Vec<u8>,
}

#[cfg(feature = "ros2")]
macro_rules! ros2_messages {
    ($($t:ty),*) => { $(impl ros2_client::Message for $t {})* };
}

#[cfg(feature = "ros2")]
ros2_messages!(
    SightingMsg,
    MapTilesMsg,
    SensingMsg,
    UavActionMsg,
    TargetStatesMsg,
    MissionMetricsMsg,
    InboxMsg,
    MissionSpecMsg
);

/// Why an incoming message was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WireError {
    /// From another mission (stale or foreign).
    #[error("mission_id {got} is not this mission's ({expected})")]
    Mission {
        /// The message's mission.
        got: u64,
        /// This mission.
        expected: u64,
    },
    /// A field outside its allowed range.
    #[error("`{field}` = {value}: {allowed}")]
    Field {
        /// The field.
        field: &'static str,
        /// Its value.
        value: String,
        /// What is accepted.
        allowed: String,
    },
    /// A map delta that does not fit the mission's maps.
    #[error("map tiles: {0}")]
    Delta(#[from] DeltaError),
    /// A mission configuration outside its allowed ranges.
    #[error("mission configuration: {0}")]
    Config(#[from] argus_core::ConfigError),
}

/// What a receiver checks messages against.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WireContext {
    /// This mission's id.
    pub mission_id: u64,
    /// The grid.
    pub grid: Grid,
    /// Number of UAVs.
    pub uavs: usize,
    /// Number of targets.
    pub targets: usize,
}

impl WireContext {
    /// The context of a mission.
    pub fn new(mission_id: u64, config: &MissionConfig) -> Self {
        Self {
            mission_id,
            grid: Grid::of(config),
            uavs: config.uavs as usize,
            targets: config.targets as usize,
        }
    }

    fn mission(&self, got: u64) -> Result<(), WireError> {
        if got == self.mission_id {
            Ok(())
        } else {
            Err(WireError::Mission {
                got,
                expected: self.mission_id,
            })
        }
    }

    /// Checks that a message is for this node's UAV `me`.
    pub fn addressed_to(&self, uav: u16, me: u16) -> Result<(), WireError> {
        if uav == me {
            Ok(())
        } else {
            Err(WireError::Field {
                field: "uav",
                value: uav.to_string(),
                allowed: format!("this node's UAV id {me}"),
            })
        }
    }

    /// Checks that a message is of the current step `now`.
    pub fn current_step(&self, step: u32, now: u32) -> Result<(), WireError> {
        if step == now {
            Ok(())
        } else {
            Err(WireError::Field {
                field: "step",
                value: step.to_string(),
                allowed: format!("the current step {now}"),
            })
        }
    }

    fn uav(&self, field: &'static str, id: u16) -> Result<(), WireError> {
        if (id as usize) < self.uavs {
            Ok(())
        } else {
            Err(WireError::Field {
                field,
                value: id.to_string(),
                allowed: format!("a UAV id in 0..{}", self.uavs),
            })
        }
    }

    fn sighting(
        &self,
        field: &'static str,
        s: SightingMsg,
        ids: usize,
        step: u32,
    ) -> Result<Sighting, WireError> {
        let cell = Cell::new(s.x, s.y);
        if s.id as usize >= ids || !self.grid.contains(cell) || s.step != step {
            return Err(WireError::Field {
                field,
                value: format!("{s:?}"),
                allowed: format!(
                    "id in 0..{ids}, a cell of the {}x{} grid, step {step}",
                    self.grid.length, self.grid.width
                ),
            });
        }
        Ok(Sighting {
            id: s.id,
            step,
            cell,
        })
    }
}

impl From<Sighting> for SightingMsg {
    fn from(s: Sighting) -> Self {
        Self {
            id: s.id,
            step: s.step,
            x: s.cell.x,
            y: s.cell.y,
        }
    }
}

impl From<SightingMsg> for Sighting {
    fn from(s: SightingMsg) -> Self {
        Self {
            id: s.id,
            step: s.step,
            cell: Cell::new(s.x, s.y),
        }
    }
}

/// Sizes in CDR (XCDR1, little endian): every primitive aligned to its own size, sequences
/// as a `u32` length and their elements, after the 4-byte encapsulation header.
struct CdrSize(usize);

impl CdrSize {
    fn new() -> Self {
        Self(4)
    }
    fn prim(&mut self, size: usize) -> &mut Self {
        // Alignment counts from the end of the encapsulation header.
        let body = self.0 - 4;
        self.0 += (size - body % size) % size + size;
        self
    }
    fn seq(&mut self, len: usize, elem: usize) -> &mut Self {
        self.prim(4);
        if len > 0 {
            self.prim(elem);
            self.0 += (len - 1) * elem;
        }
        self
    }
    fn sightings(&mut self, len: usize) -> &mut Self {
        self.prim(4);
        for _ in 0..len {
            self.prim(2).prim(4).prim(4).prim(4);
        }
        self
    }
}

impl MapTilesMsg {
    /// Its size on the wire (CDR, with the encapsulation header), in bytes.
    pub fn payload_bytes(&self) -> usize {
        let mut c = CdrSize::new();
        c.prim(8).prim(2).prim(8).prim(4).prim(4);
        c.seq(self.tile_ids.len(), 4)
            .seq(self.tile_masks.len(), 8)
            .seq(self.stamps.len(), 2)
            .sightings(self.uav_sightings.len())
            .sightings(self.target_sightings.len());
        c.prim(4).prim(1);
        // The tag: bytes, unaligned.
        c.0 += TAG_LEN;
        c.0
    }

    /// The wire form of a delta.
    pub fn from_delta(mission_id: u64, d: &MapDelta) -> Self {
        Self {
            mission_id,
            from_uav: d.from,
            incarnation: 0,
            step: d.step,
            version: d.version,
            tile_ids: d.tile_ids.clone(),
            tile_masks: d.tile_masks.clone(),
            stamps: d.stamps.clone(),
            uav_sightings: d.uav_sightings.iter().map(|&s| s.into()).collect(),
            target_sightings: d.target_sightings.iter().map(|&s| s.into()).collect(),
            unsensed_steps: 0,
            inbox_skipped: false,
            auth: [0; TAG_LEN],
        }
    }

    /// The delta, if it belongs to this mission, comes from one of its UAVs and fits its maps
    /// at step `now` (see [`check_delta`]).
    pub fn into_delta(self, ctx: &WireContext, now: u32) -> Result<MapDelta, WireError> {
        ctx.mission(self.mission_id)?;
        ctx.uav("from_uav", self.from_uav)?;
        let d = MapDelta {
            from: self.from_uav,
            step: self.step,
            version: self.version,
            tile_ids: self.tile_ids,
            tile_masks: self.tile_masks,
            stamps: self.stamps,
            uav_sightings: self.uav_sightings.into_iter().map(Into::into).collect(),
            target_sightings: self.target_sightings.into_iter().map(Into::into).collect(),
        };
        check_delta(&d, TileLayout::new(ctx.grid), ctx.uavs, ctx.targets, now)?;
        Ok(d)
    }
}

impl SensingMsg {
    /// The wire form of UAV `uav`'s sensing.
    pub fn from_sensing(mission_id: u64, uav: u16, s: &Sensing) -> Self {
        let list = |v: &[(u16, Cell)]| {
            v.iter()
                .map(|&(id, c)| SightingMsg {
                    id,
                    step: s.step,
                    x: c.x,
                    y: c.y,
                })
                .collect()
        };
        Self {
            mission_id,
            uav,
            step: s.step,
            x: s.cell.x,
            y: s.cell.y,
            targets: list(&s.targets),
            uavs_in_fov: list(&s.uavs_in_fov),
            uavs_in_range: list(&s.uavs_in_range),
            auth: [0; TAG_LEN],
        }
    }

    /// The sensing, if it is this mission's, for UAV `me`, with on-grid cells and known ids.
    pub fn into_sensing(self, ctx: &WireContext, me: u16) -> Result<Sensing, WireError> {
        ctx.mission(self.mission_id)?;
        ctx.addressed_to(self.uav, me)?;
        let cell = Cell::new(self.x, self.y);
        if !ctx.grid.contains(cell) {
            return Err(WireError::Field {
                field: "x, y",
                value: format!("({}, {})", self.x, self.y),
                allowed: format!("a cell of the {}x{} grid", ctx.grid.length, ctx.grid.width),
            });
        }
        let step = self.step;
        let list = |field, v: Vec<SightingMsg>, ids| {
            v.into_iter()
                .map(|s| ctx.sighting(field, s, ids, step).map(|s| (s.id, s.cell)))
                .collect::<Result<Vec<_>, _>>()
        };
        Ok(Sensing {
            step,
            cell,
            targets: list("targets", self.targets, ctx.targets)?,
            uavs_in_fov: list("uavs_in_fov", self.uavs_in_fov, ctx.uavs)?,
            uavs_in_range: list("uavs_in_range", self.uavs_in_range, ctx.uavs)?,
        })
    }
}

impl UavActionMsg {
    /// The UAV id and action, if the message is this mission's, for step `step`, from a
    /// known UAV, with an action index below 9.
    pub fn into_action(self, ctx: &WireContext, step: u32) -> Result<(u16, Action), WireError> {
        ctx.mission(self.mission_id)?;
        ctx.uav("uav", self.uav)?;
        // A bad index is malformed whatever its step.
        let action = Action::from_index(usize::from(self.action)).ok_or(WireError::Field {
            field: "action",
            value: self.action.to_string(),
            allowed: format!("an action index in 0..{}", Action::COUNT),
        })?;
        ctx.current_step(self.step, step)?;
        Ok((self.uav, action))
    }
}

impl InboxMsg {
    /// The relayed deltas, if the inbox is this mission's, for UAV `me` at step `step`. Each
    /// delta is checked on its own by [`MapTilesMsg::into_delta`].
    pub fn into_deltas(
        self,
        ctx: &WireContext,
        me: u16,
        step: u32,
    ) -> Result<Vec<MapTilesMsg>, WireError> {
        ctx.mission(self.mission_id)?;
        ctx.addressed_to(self.uav, me)?;
        ctx.current_step(self.step, step)?;
        if self.deltas.len() >= ctx.uavs {
            return Err(WireError::Field {
                field: "deltas",
                value: format!("{} deltas", self.deltas.len()),
                allowed: format!("at most one per peer ({})", ctx.uavs.saturating_sub(1)),
            });
        }
        Ok(self.deltas)
    }
}

impl MissionSpecMsg {
    /// The wire form of a mission, tagged for every role of `keys` (the mission's name and
    /// credentials).
    pub fn new(
        mission_id: u64,
        keys: &MissionKeys,
        config: &MissionConfig,
        viz_every: u32,
    ) -> Self {
        let mut m = Self {
            mission_id,
            mission: keys.name().to_owned(),
            config_json: serde_json::to_string(config).expect("a MissionConfig is plain data"),
            viz_every,
            auth: Vec::new(),
        };
        // One encoding, one tag of it per node.
        let mut body = Vec::new();
        auth::write_body(&m, &mut body);
        let tags: Vec<u8> = keys
            .all()
            .flat_map(|k| {
                k.tag(Self::KIND, |w| {
                    w.write_all(&body).expect("a MAC takes any bytes")
                })
            })
            .collect();
        m.auth = tags;
        m
    }

    const KIND: &'static str = "argus_msgs/msg/MissionSpec";

    /// Checks that this is mission `name`'s spec, tagged for `role` under `key` (the node's
    /// own), and returns its configuration, parsed and validated.
    pub fn open(&mut self, name: &str, role: Role, key: &Key) -> Result<MissionConfig, WireError> {
        if self.mission != name {
            return Err(WireError::Field {
                field: "mission",
                value: format!("{:?}", self.mission),
                allowed: format!("{name:?}, the mission this node was started for"),
            });
        }
        let config = self.config()?;
        let slot = MissionKeys::slot(role, config.uavs as usize) * TAG_LEN;
        let tags = std::mem::take(&mut self.auth);
        let ok = tags.len() == (config.uavs as usize + 1) * TAG_LEN
            && key.verify(
                Self::KIND,
                |w| auth::write_body(&*self, w),
                &tags[slot..slot + TAG_LEN],
            );
        self.auth = tags;
        if ok {
            Ok(config)
        } else {
            Err(auth::forged(&role.to_string()))
        }
    }

    /// The mission's configuration, parsed and validated.
    pub fn config(&self) -> Result<MissionConfig, WireError> {
        let config: MissionConfig =
            serde_json::from_str(&self.config_json).map_err(|e| WireError::Field {
                field: "config_json",
                value: format!("{} bytes", self.config_json.len()),
                allowed: format!("a mission configuration as JSON ({e})"),
            })?;
        config.validate()?;
        Ok(config)
    }
}

impl TargetStatesMsg {
    /// The target positions, if the message is this mission's, for step `step`, with one
    /// finite on-grid position per target.
    pub fn into_positions(
        self,
        ctx: &WireContext,
        step: u32,
    ) -> Result<Vec<(f64, f64)>, WireError> {
        ctx.mission(self.mission_id)?;
        let field = |field, value: String, allowed: String| WireError::Field {
            field,
            value,
            allowed,
        };
        ctx.current_step(self.step, step)?;
        if self.x.len() != ctx.targets || self.y.len() != ctx.targets {
            return Err(field(
                "x, y",
                format!("{} and {} positions", self.x.len(), self.y.len()),
                format!("{} of each", ctx.targets),
            ));
        }
        let (l, w) = (f64::from(ctx.grid.length), f64::from(ctx.grid.width));
        self.x
            .into_iter()
            .zip(self.y)
            .map(|(x, y)| {
                if (0.0..=l).contains(&x) && (0.0..=w).contains(&y) {
                    Ok((x, y))
                } else {
                    Err(field(
                        "x, y",
                        format!("({x}, {y})"),
                        format!("in [0, {l}] x [0, {w}]"),
                    ))
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use argus_core::{Mission, MissionConfig};

    fn ctx() -> (MissionConfig, WireContext) {
        let cfg = MissionConfig::default();
        let ctx = WireContext::new(77, &cfg);
        (cfg, ctx)
    }

    #[test]
    fn a_delta_survives_the_wire() {
        let (cfg, ctx) = ctx();
        let mut m = Mission::new(cfg).unwrap();
        m.step(&[Action::STAY; 5]);
        let mut d = MapDelta::default();
        m.agents()[2].knowledge().delta_since(2, 0, 1, &mut d);
        assert!(!d.tile_ids.is_empty());
        let back = MapTilesMsg::from_delta(77, &d).into_delta(&ctx, 1).unwrap();
        assert_eq!(back, d);
    }

    #[test]
    fn foreign_stale_and_malformed_deltas_are_refused() {
        let (_, ctx) = ctx();
        let good = MapTilesMsg {
            mission_id: 77,
            from_uav: 1,
            step: 3,
            tile_ids: vec![0],
            tile_masks: vec![argus_core::maps::ALL_CELLS],
            stamps: vec![2; argus_core::maps::TILE_CELLS],
            ..MapTilesMsg::default()
        };
        good.clone().into_delta(&ctx, 3).unwrap();
        let e = MapTilesMsg {
            mission_id: 78,
            ..good.clone()
        }
        .into_delta(&ctx, 3);
        assert!(matches!(e, Err(WireError::Mission { got: 78, .. })));
        let e = MapTilesMsg {
            from_uav: 5,
            ..good.clone()
        }
        .into_delta(&ctx, 3);
        assert!(e.unwrap_err().to_string().contains("from_uav"));
        let e = MapTilesMsg {
            stamps: vec![2; argus_core::maps::TILE_CELLS - 1],
            ..good.clone()
        }
        .into_delta(&ctx, 3);
        assert!(matches!(e, Err(WireError::Delta(DeltaError::Shape { .. }))));
        assert!(good.clone().into_delta(&ctx, 2).is_err(), "from the future");
        let mut off_grid = good;
        off_grid.target_sightings.push(SightingMsg {
            id: 0,
            step: 3,
            x: 50,
            y: 0,
        });
        assert!(off_grid.into_delta(&ctx, 3).is_err());
    }

    #[test]
    fn sensing_round_trips_and_is_checked() {
        let (cfg, ctx) = ctx();
        let m = Mission::new(cfg).unwrap();
        let s = m.agents()[3].sensing().clone();
        let msg = SensingMsg::from_sensing(77, 3, &s);
        assert_eq!(msg.clone().into_sensing(&ctx, 3).unwrap(), s);
        assert!(
            msg.clone().into_sensing(&ctx, 2).is_err(),
            "another UAV's sensing"
        );
        let mut bad = msg;
        bad.targets.push(SightingMsg {
            id: 10,
            step: 0,
            x: 1,
            y: 1,
        });
        let e = bad.into_sensing(&ctx, 3).unwrap_err();
        assert!(e.to_string().contains("targets"), "{e}");
    }

    #[test]
    fn actions_and_targets_are_checked() {
        let (_, ctx) = ctx();
        let a = UavActionMsg {
            mission_id: 77,
            uav: 4,
            incarnation: 1,
            step: 9,
            action: 8,
            auth: [0; TAG_LEN],
        };
        assert_eq!(
            a.into_action(&ctx, 9).unwrap(),
            (4, Action::from_index(8).unwrap())
        );
        assert!(UavActionMsg { action: 9, ..a }
            .into_action(&ctx, 9)
            .is_err());
        assert!(UavActionMsg { uav: 5, ..a }.into_action(&ctx, 9).is_err());
        assert!(a.into_action(&ctx, 10).is_err(), "stale");
        let bad_and_stale = UavActionMsg { action: 9, ..a }
            .into_action(&ctx, 10)
            .unwrap_err();
        assert!(
            bad_and_stale.to_string().contains("action"),
            "{bad_and_stale}"
        );
        let t = TargetStatesMsg {
            mission_id: 77,
            step: 1,
            x: vec![0.5; 10],
            y: vec![50.0; 10],
            auth: [0; TAG_LEN],
        };
        assert_eq!(t.clone().into_positions(&ctx, 1).unwrap().len(), 10);
        let mut nan = t.clone();
        nan.x[3] = f64::NAN;
        assert!(nan.into_positions(&ctx, 1).is_err());
        let short = TargetStatesMsg {
            x: vec![0.5; 9],
            ..t
        };
        assert!(short.into_positions(&ctx, 1).is_err());
    }
}
