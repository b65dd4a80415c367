//! The radio of the distributed runtime, played by `world_node`: it mirrors every UAV's maps,
//! from what the UAV's sensing changed (its published deltas) and what it merged (the
//! deliveries it acknowledged), and hands each receiver, from each in-range peer, the tiles
//! and sightings of the peer that tell it something new. (The in-process simulator has its
//! peers' maps at hand and merges them directly: `Knowledge::merge_peer`.)
//!
//! A receiver's maps only grow, and each mirror is a lower bound of its UAV's maps (everything
//! the UAV published or acknowledged, it holds). So a tile of the sender that the receiver has
//! acknowledged, or whose every cell the receiver's own mirror already matches, would change
//! nothing in a merge; sending the rest makes every merge equal the full-map merge
//! (docs/model.md §3.5) at the bandwidth of what is new to the receiver, not of everything
//! its peers hold. What was sent counts only once the receiver acknowledges it
//! ([`Relay::acknowledge`]): a lost or unanswered delivery is sent again, and merging by max
//! makes the repeat harmless. A receiver that restarted with empty maps is forgotten
//! ([`Relay::forget_receiver`]) and gets everything its peers hold.

use crate::geometry::{Cell, Grid};
use crate::maps::{
    check_delta, for_each_cell, merge_version, newer_cells, raise_stamps, DeltaError, MapDelta,
    Sighting, SightingTable, TileLayout, ALL_CELLS, TILE_CELLS,
};

/// What one receiver will hold once it has merged the deliveries made to it so far this step,
/// where that is more than its mirror: a later sender's tile or sighting that adds nothing to
/// it is not sent again. Entries are valid only when their generation is the current one, so
/// starting a receiver clears nothing.
#[derive(Clone, Debug)]
struct Promised {
    receiver: usize,
    generation: u32,
    /// Per tile: the generation of its entry in `stamps`.
    tile_gen: Vec<u32>,
    stamps: Vec<u16>,
    uavs: PromisedSightings,
    targets: PromisedSightings,
}

/// Per (row of the sighting window, id): generation, `step + 1` and cell promised.
#[derive(Clone, Debug)]
struct PromisedSightings {
    ids: usize,
    window: u32,
    entries: Vec<(u32, u32, Cell)>,
}

impl PromisedSightings {
    fn new(ids: usize, window: u32) -> Self {
        Self {
            ids,
            window,
            entries: vec![(0, 0, Cell::default()); ids * window as usize],
        }
    }

    /// Whether `s` adds nothing to `own` and what was promised in `generation`; otherwise it
    /// is promised now (by the rule of [`SightingTable::record`]).
    fn known(&mut self, generation: u32, own: &SightingTable, s: Sighting) -> bool {
        if own.covers(s) {
            return true;
        }
        let e = &mut self.entries[(s.step % self.window) as usize * self.ids + s.id as usize];
        let step1 = s.step + 1;
        if e.0 == generation && (e.1 > step1 || (e.1 == step1 && s.cell <= e.2)) {
            return true;
        }
        if e.0 != generation || e.1 < step1 || s.cell > e.2 {
            *e = (generation, step1, s.cell);
        }
        false
    }
}

/// The relay's copy of one UAV's maps, with the sender's tile versions and, for sighting
/// rows, the version of the delta that last changed them.
#[derive(Clone, Debug)]
struct Mirror {
    step: u32,
    version: u32,
    stamps: Vec<u16>,
    tile_version: Vec<u32>,
    uavs: SightingTable,
    targets: SightingTable,
}

/// Mirrors of every UAV's published maps, and what each receiver already got from each sender.
#[derive(Clone, Debug)]
pub struct Relay {
    layout: TileLayout,
    uavs: usize,
    targets: usize,
    mirrors: Vec<Mirror>,
    /// `acked[receiver * uavs + sender]`: highest sender tile version the receiver has
    /// acknowledged.
    acked: Vec<u32>,
    /// `pending[receiver * uavs + sender]`: highest sender tile version sent, not yet
    /// acknowledged.
    pending: Vec<u32>,
    promised: Promised,
    /// Per receiver: everything delivered to it this step, and whether it acknowledged it.
    delivered: Vec<(MapDelta, bool)>,
}

impl Mirror {
    /// Raises the mirror to `d` (element-wise max); a tile or row that changes takes
    /// `version`, which must be above every version the mirror holds.
    fn raise(&mut self, d: &MapDelta, version: u32) {
        for (id, mask, stamps) in d.tiles() {
            let tile = &mut self.stamps[id * TILE_CELLS..(id + 1) * TILE_CELLS];
            let changed = if mask == ALL_CELLS {
                raise_stamps(tile, stamps)
            } else {
                let mut changed = false;
                let mut next = stamps.iter();
                for_each_cell(mask, |c| {
                    let s = *next.next().expect("one stamp per selected cell");
                    changed |= s > tile[c];
                    tile[c] = tile[c].max(s);
                });
                changed
            };
            if changed {
                self.tile_version[id] = self.tile_version[id].max(version);
            }
        }
        self.step = self.step.max(d.step);
        self.version = self.version.max(version);
        for &s in &d.uav_sightings {
            self.uavs.record(s, version);
        }
        for &s in &d.target_sightings {
            self.targets.record(s, version);
        }
    }
}

impl Relay {
    /// A relay for `uavs` UAVs and `targets` target ids on `grid`, sightings remembered for
    /// `window` steps.
    pub fn new(grid: Grid, uavs: usize, targets: usize, window: u32) -> Self {
        let layout = TileLayout::new(grid);
        let mirror = Mirror {
            step: 0,
            version: 0,
            stamps: vec![0; layout.count() * TILE_CELLS],
            tile_version: vec![0; layout.count()],
            uavs: SightingTable::new(uavs, window),
            targets: SightingTable::new(targets, window),
        };
        Self {
            layout,
            uavs,
            targets,
            mirrors: vec![mirror; uavs],
            acked: vec![0; uavs * uavs],
            pending: vec![0; uavs * uavs],
            promised: Promised {
                receiver: 0,
                generation: 0,
                tile_gen: vec![0; layout.count()],
                stamps: vec![0; layout.count() * TILE_CELLS],
                uavs: PromisedSightings::new(uavs, window),
                targets: PromisedSightings::new(targets, window),
            },
            delivered: vec![(MapDelta::default(), false); uavs],
        }
    }

    /// Takes in a UAV's published delta at step `now` (the mirror is raised to it, changes
    /// taking the sender's version). A delta that does not fit is refused whole.
    pub fn accept(&mut self, d: &MapDelta, now: u32) -> Result<(), DeltaError> {
        if d.from as usize >= self.uavs {
            return Err(DeltaError::Sender {
                id: d.from,
                uavs: self.uavs,
            });
        }
        check_delta(d, self.layout, self.uavs, self.targets, now)?;
        self.mirrors[d.from as usize].raise(d, d.version);
        Ok(())
    }

    /// Starts this step's deliveries to `receiver`: call it once before them (the
    /// deliveries of a step to one receiver are made one after another).
    pub fn start_receiver(&mut self, receiver: usize) {
        let p = &mut self.promised;
        p.receiver = receiver;
        p.generation += 1;
    }

    /// Writes into `out` what of `sender`'s mirror `receiver` has not acknowledged and would
    /// learn from: tiles with a cell newer than in the receiver's mirror and in this step's
    /// earlier deliveries to it, and sightings it holds neither. It counts as received once
    /// [`Self::acknowledge`]d. The caller decides who is in range, and has called
    /// [`Self::start_receiver`] for this step's deliveries to `receiver`.
    pub fn deliver(&mut self, receiver: usize, sender: usize, out: &mut MapDelta) {
        debug_assert_eq!(self.promised.receiver, receiver, "start_receiver first");
        out.clear();
        let m = &self.mirrors[sender];
        let own = &self.mirrors[receiver];
        let promised = &mut self.promised;
        let generation = promised.generation;
        let k = receiver * self.uavs + sender;
        let done = self.acked[k];
        out.from = sender as u16;
        out.step = m.step;
        out.version = m.version;
        for (id, &v) in m.tile_version.iter().enumerate() {
            if v <= done {
                continue;
            }
            let cells = id * TILE_CELLS..(id + 1) * TILE_CELLS;
            let theirs = &m.stamps[cells.clone()];
            let fresh = promised.tile_gen[id] == generation;
            let known = if fresh {
                &promised.stamps[cells.clone()]
            } else {
                &own.stamps[cells.clone()]
            };
            // The cells that tell the receiver something: only they are sent.
            let mask = newer_cells(theirs, known);
            if mask == 0 {
                continue;
            }
            if !fresh {
                promised.stamps[cells.clone()].copy_from_slice(&own.stamps[cells.clone()]);
                promised.tile_gen[id] = generation;
            }
            // The promise takes the sent cells: exactly where `theirs` is the larger.
            raise_stamps(&mut promised.stamps[cells.clone()], theirs);
            out.push_tile(id as u32, mask, theirs);
        }
        m.uavs.for_each_changed(done, m.step, |s| {
            if !promised.uavs.known(generation, &own.uavs, s) {
                out.uav_sightings.push(s);
            }
        });
        m.targets.for_each_changed(done, m.step, |s| {
            if !promised.targets.known(generation, &own.targets, s) {
                out.target_sightings.push(s);
            }
        });
        self.pending[k] = self.pending[k].max(m.version);
        let (all, _) = &mut self.delivered[receiver];
        all.tile_ids.extend_from_slice(&out.tile_ids);
        all.tile_masks.extend_from_slice(&out.tile_masks);
        all.stamps.extend_from_slice(&out.stamps);
        all.uav_sightings.extend_from_slice(&out.uav_sightings);
        all.target_sightings
            .extend_from_slice(&out.target_sightings);
    }

    /// `receiver` has merged everything delivered to it so far.
    pub fn acknowledge(&mut self, receiver: usize) {
        let row = receiver * self.uavs..(receiver + 1) * self.uavs;
        for (a, &p) in self.acked[row.clone()].iter_mut().zip(&self.pending[row]) {
            *a = (*a).max(p);
        }
        self.delivered[receiver].1 = true;
    }

    /// Ends step `t`: every receiver's mirror learns what it acknowledged merging at this step
    /// (after all of the step's deliveries were made, so that a delivery carries its sender's
    /// maps as they stood before this step's merges). Deliveries not acknowledged are dropped.
    pub fn end_step(&mut self, t: u32) {
        for (r, (all, acked)) in self.delivered.iter_mut().enumerate() {
            if *acked {
                self.mirrors[r].raise(all, merge_version(t));
            }
            all.clear();
            *acked = false;
        }
    }

    /// `receiver` lost its maps (a restarted process): its mirror is empty again, and
    /// everything is to be sent again.
    pub fn forget_receiver(&mut self, receiver: usize) {
        let row = receiver * self.uavs..(receiver + 1) * self.uavs;
        self.acked[row.clone()].fill(0);
        self.pending[row].fill(0);
        self.delivered[receiver].0.clear();
        self.delivered[receiver].1 = false;
        let m = &mut self.mirrors[receiver];
        *m = Mirror {
            step: 0,
            version: 0,
            stamps: vec![0; m.stamps.len()],
            tile_version: vec![0; m.tile_version.len()],
            uavs: SightingTable::new(self.uavs, m.uavs.window()),
            targets: SightingTable::new(self.targets, m.targets.window()),
        };
    }
}
