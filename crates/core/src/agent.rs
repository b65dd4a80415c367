//! One UAV's side of the mission: its maps, its random stream and what it last sensed.
//!
//! An [`Agent`] learns about the world only through [`Sensing`] (from the world) and
//! [`MapDelta`]s (from peers, relayed by the world); it emits its own delta and an action.
//! The in-process simulator and `uav_node` drive the same type.

use crate::config::MissionConfig;
use crate::geometry::{Action, Cell, Footprint, Grid};
use crate::maps::{DeltaError, Knowledge, MapDelta, ObsParams, PreMerge, StampGrid};
use crate::policy::{AgentView, Policy};
use crate::rng::{uav_stream, Rng};
use crate::sensing::Sensing;
use std::sync::Arc;

/// A UAV agent: local maps, random stream, last sensing.
#[derive(Clone, Debug)]
pub struct Agent {
    id: u16,
    config: Arc<MissionConfig>,
    footprint: Arc<Footprint>,
    knowledge: Knowledge,
    sensing: Sensing,
    rng: Rng,
    published: u32,
}

impl Agent {
    /// Agent `id` of a mission with a validated configuration.
    pub fn new(config: Arc<MissionConfig>, footprint: Arc<Footprint>, id: u16) -> Self {
        let knowledge = Knowledge::new(
            Grid::of(&config),
            config.uavs as usize,
            config.targets as usize,
            config.sighting_window(),
        );
        Self {
            id,
            rng: uav_stream(config.seed, id),
            config,
            footprint,
            knowledge,
            sensing: Sensing::default(),
            published: 0,
        }
    }

    /// This UAV's id.
    pub fn id(&self) -> u16 {
        self.id
    }

    /// Its maps.
    pub fn knowledge(&self) -> &Knowledge {
        &self.knowledge
    }

    /// What it sensed last.
    pub fn sensing(&self) -> &Sensing {
        &self.sensing
    }

    /// The current step (of the last sensing).
    pub fn step(&self) -> u32 {
        self.sensing.step
    }

    /// Takes in this step's sensing: MC over the FOV, targets in the FOV, UAVs in range (and
    /// in the FOV, with `mu_from_fov`).
    pub fn sense(&mut self, s: &Sensing) {
        self.sense_with(|own| own.clone_from(s));
    }

    /// [`Self::sense`] of the sensing that `fill` writes into this agent's own record (the
    /// in-process mission's world writes it there, with no copy).
    pub fn sense_with(&mut self, fill: impl FnOnce(&mut Sensing)) {
        fill(&mut self.sensing);
        let s = &self.sensing;
        self.knowledge.observe_fov(&self.footprint, s.cell, s.step);
        self.record_sightings();
    }

    /// The first half of [`Self::sense_with`], for the in-process mission: stamps this
    /// agent's FOV around `cell` at step `t` into its maps and, in the same pass, into the
    /// world's map `world`, whose footprint `world_fov` must be this agent's (checked in
    /// debug builds). [`Self::sense_stamped`] must follow with the sensing of that cell and
    /// step.
    pub(crate) fn stamp_fov_also(
        &mut self,
        world: &mut StampGrid,
        world_fov: &Footprint,
        cell: Cell,
        t: u32,
    ) {
        debug_assert_eq!(
            world_fov, &*self.footprint,
            "one footprint for world and agent"
        );
        self.knowledge
            .observe_fov_also(Some(world), &self.footprint, cell, t);
    }

    /// The second half of [`Self::sense_with`], after [`Self::stamp_fov_also`]: takes in the
    /// sensing that `fill` writes, but for its FOV, already stamped.
    pub(crate) fn sense_stamped(&mut self, fill: impl FnOnce(&mut Sensing)) {
        fill(&mut self.sensing);
        debug_assert_eq!(
            self.knowledge.cells().last_seen(self.sensing.cell),
            Some(self.sensing.step),
            "the FOV of this sensing is stamped first"
        );
        self.record_sightings();
    }

    /// Records the sightings of the last sensing: targets in the FOV, UAVs in range (and in
    /// the FOV, with `mu_from_fov`).
    fn record_sightings(&mut self) {
        let s = &self.sensing;
        let t = s.step;
        for &(k, c) in &s.targets {
            self.knowledge.record_target(k, c, t);
        }
        let in_fov: &[(u16, Cell)] = if self.config.mu_from_fov {
            &s.uavs_in_fov
        } else {
            &[]
        };
        // A UAV both in range and in the FOV is recorded twice at one cell: a no-op.
        for &(j, c) in s.uavs_in_range.iter().chain(in_fov) {
            self.knowledge.record_uav(j, c, t);
        }
    }

    /// Writes what this UAV's sensing changed since its last publish (tiles and sighting
    /// rows): the relay learns what it merged from the deliveries it acknowledged.
    pub fn publish(&mut self, out: &mut MapDelta) {
        let t = self.sensing.step;
        let (since, centre) = (self.published, self.sensing.cell);
        self.knowledge
            .sensed_fov_since(self.id, since, t, &self.footprint, centre, out);
        self.published = out.version;
    }

    /// Merges a peer's delta; refused whole if it does not fit the maps.
    pub fn merge(&mut self, d: &MapDelta) -> Result<(), DeltaError> {
        self.knowledge.merge(d, self.sensing.step)
    }

    /// [`Self::merge`] for a delta already checked against this mission (the relay's output).
    pub fn merge_trusted(&mut self, d: &MapDelta) {
        self.knowledge.merge_trusted(d, self.sensing.step);
    }

    /// Merges in-process, from a peer at the same step, what changed in its maps after version
    /// `since`, as they stood before this step's merges ([`Knowledge::merge_peer`]; `saved`
    /// and `peer_saved` are this agent's and the peer's [`PreMerge`]).
    pub fn merge_peer(
        &mut self,
        saved: &mut PreMerge,
        peer: &Agent,
        peer_saved: &PreMerge,
        since: u32,
    ) {
        self.knowledge
            .merge_peer(saved, &peer.knowledge, peer_saved, since, self.sensing.step);
    }

    /// Writes o_t (docs/model.md §4) into `out` (`4 * crop * crop` floats).
    pub fn observe(&self, out: &mut [f32]) {
        self.knowledge.write_observation(
            self.id,
            self.sensing.cell,
            self.sensing.step,
            ObsParams::of(&self.config),
            out,
        );
    }

    /// Writes o_t's compact form (docs/model.md §4.1) into `out`
    /// (`compact::compact_len(crop)` values).
    pub fn observe_compact(&self, out: &mut [u16]) {
        crate::compact::write_compact(
            &self.knowledge,
            self.id,
            self.sensing.cell,
            self.sensing.step,
            ObsParams::of(&self.config),
            out,
        );
    }

    /// Asks `policy` for the next action from this agent's local knowledge only.
    pub fn act(&mut self, policy: &mut dyn Policy) -> Action {
        let view = AgentView {
            id: self.id,
            config: &self.config,
            footprint: &self.footprint,
            sensing: &self.sensing,
            knowledge: &self.knowledge,
        };
        policy.act(&view, &mut self.rng)
    }

    /// The agent's random stream (for policies driven from outside, such as a batched net).
    pub fn rng(&mut self) -> &mut Rng {
        &mut self.rng
    }
}
