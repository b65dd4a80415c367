//! The radio, played by the world: it mirrors every UAV's published maps and hands each
//! receiver exactly the tiles it has not yet received from each in-range peer.
//!
//! A receiver's maps only grow, so the tiles it has acknowledged from a peer are already
//! dominated; sending the rest makes every merge equal the full-map merge (docs/model.md §3.5)
//! at delta bandwidth. What was sent counts only once the receiver acknowledges it
//! ([`Relay::acknowledge`]): a lost or unanswered delivery is sent again, and merging by max
//! makes the repeat harmless. A receiver that restarted with empty maps is forgotten
//! ([`Relay::forget_receiver`]) and gets everything its peers hold.

use crate::geometry::Grid;
use crate::maps::{check_delta, DeltaError, MapDelta, SightingTable, TileLayout, TILE_CELLS};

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
    tiles_relayed: u64,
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
            tiles_relayed: 0,
        }
    }

    /// Takes in a UAV's published delta at step `now` (tiles newer than the mirror's replace
    /// them, sightings are recorded). A delta that does not fit is refused whole.
    pub fn accept(&mut self, d: &MapDelta, now: u32) -> Result<(), DeltaError> {
        if d.from as usize >= self.uavs {
            return Err(DeltaError::Sender {
                id: d.from,
                uavs: self.uavs,
            });
        }
        check_delta(d, self.layout, self.uavs, self.targets, now)?;
        self.accept_trusted(d);
        Ok(())
    }

    /// [`Self::accept`] for a delta known to fit (an in-process agent's own output).
    pub fn accept_trusted(&mut self, d: &MapDelta) {
        let m = &mut self.mirrors[d.from as usize];
        for (i, (&id, &v)) in d.tile_ids.iter().zip(&d.tile_versions).enumerate() {
            let id = id as usize;
            if v > m.tile_version[id] {
                m.tile_version[id] = v;
                m.stamps[id * TILE_CELLS..(id + 1) * TILE_CELLS].copy_from_slice(d.tile(i));
            }
        }
        m.step = m.step.max(d.step);
        m.version = m.version.max(d.version);
        for &s in &d.uav_sightings {
            m.uavs.record(s, d.version);
        }
        for &s in &d.target_sightings {
            m.targets.record(s, d.version);
        }
    }

    /// Writes into `out` what `receiver` has not yet acknowledged of `sender`'s mirror; it
    /// counts as received once [`Self::acknowledge`]d. The caller decides who is in range.
    pub fn deliver(&mut self, receiver: usize, sender: usize, out: &mut MapDelta) {
        out.clear();
        let m = &self.mirrors[sender];
        let k = receiver * self.uavs + sender;
        let done = self.acked[k];
        out.from = sender as u16;
        out.step = m.step;
        out.version = m.version;
        for (id, &v) in m.tile_version.iter().enumerate() {
            if v > done {
                out.tile_ids.push(id as u32);
                out.tile_versions.push(v);
                out.stamps
                    .extend_from_slice(&m.stamps[id * TILE_CELLS..(id + 1) * TILE_CELLS]);
            }
        }
        self.tiles_relayed += out.tile_ids.len() as u64;
        m.uavs
            .for_each_changed(done, m.step, |s| out.uav_sightings.push(s));
        m.targets
            .for_each_changed(done, m.step, |s| out.target_sightings.push(s));
        self.pending[k] = self.pending[k].max(m.version);
    }

    /// `receiver` has merged everything delivered to it so far.
    pub fn acknowledge(&mut self, receiver: usize) {
        let row = receiver * self.uavs..(receiver + 1) * self.uavs;
        for (a, &p) in self.acked[row.clone()].iter_mut().zip(&self.pending[row]) {
            *a = (*a).max(p);
        }
    }

    /// `receiver` lost its maps (a restarted process): everything is to be sent again.
    pub fn forget_receiver(&mut self, receiver: usize) {
        let row = receiver * self.uavs..(receiver + 1) * self.uavs;
        self.acked[row.clone()].fill(0);
        self.pending[row].fill(0);
    }

    /// Tiles handed to receivers so far.
    pub fn tiles_relayed(&self) -> u64 {
        self.tiles_relayed
    }
}
