//! The radio, played by the world: it mirrors every UAV's published maps and hands each
//! receiver exactly the tiles it has not yet received from each in-range peer.
//!
//! A receiver's maps only grow, so the tiles it already got from a peer are already dominated;
//! sending the rest makes every merge equal the spec's full-map merge at delta bandwidth.

use crate::geometry::Grid;
use crate::maps::{check_delta, DeltaError, MapDelta, Sighting, TileLayout, TILE_CELLS};

#[derive(Clone, Debug, Default)]
struct Mirror {
    step: u32,
    version: u32,
    stamps: Vec<u16>,
    tile_version: Vec<u32>,
    uav_sightings: Vec<Sighting>,
    target_sightings: Vec<Sighting>,
}

/// Mirrors of every UAV's published maps, and what each receiver already got from each sender.
#[derive(Clone, Debug)]
pub struct Relay {
    layout: TileLayout,
    uavs: usize,
    targets: usize,
    mirrors: Vec<Mirror>,
    /// `delivered[receiver * uavs + sender]`: highest sender tile version delivered.
    delivered: Vec<u32>,
    tiles_relayed: u64,
}

impl Relay {
    /// A relay for `uavs` UAVs and `targets` target ids on `grid`.
    pub fn new(grid: Grid, uavs: usize, targets: usize) -> Self {
        let layout = TileLayout::new(grid);
        let mirror = Mirror {
            stamps: vec![0; layout.count() * TILE_CELLS],
            tile_version: vec![0; layout.count()],
            ..Mirror::default()
        };
        Self {
            layout,
            uavs,
            targets,
            mirrors: vec![mirror; uavs],
            delivered: vec![0; uavs * uavs],
            tiles_relayed: 0,
        }
    }

    /// Takes in a UAV's published delta (tiles newer than the mirror's replace them; the
    /// sightings replace the mirror's). A delta that does not fit is refused whole.
    pub fn accept(&mut self, d: &MapDelta) -> Result<(), DeltaError> {
        if d.from as usize >= self.uavs {
            return Err(DeltaError::Sender {
                id: d.from,
                uavs: self.uavs,
            });
        }
        check_delta(d, self.layout, self.uavs, self.targets)?;
        let m = &mut self.mirrors[d.from as usize];
        for (i, (&id, &v)) in d.tile_ids.iter().zip(&d.tile_versions).enumerate() {
            let id = id as usize;
            if v > m.tile_version[id] {
                m.tile_version[id] = v;
                m.stamps[id * TILE_CELLS..(id + 1) * TILE_CELLS].copy_from_slice(d.tile(i));
            }
        }
        m.step = d.step;
        m.version = m.version.max(d.version);
        m.uav_sightings.clone_from(&d.uav_sightings);
        m.target_sightings.clone_from(&d.target_sightings);
        Ok(())
    }

    /// Writes into `out` what `receiver` has not yet received of `sender`'s mirror, and
    /// records it as delivered. The caller decides who is in range.
    pub fn deliver(&mut self, receiver: usize, sender: usize, out: &mut MapDelta) {
        out.clear();
        let m = &self.mirrors[sender];
        let done = &mut self.delivered[receiver * self.uavs + sender];
        out.from = sender as u16;
        out.step = m.step;
        out.version = m.version;
        for (id, &v) in m.tile_version.iter().enumerate() {
            if v > *done {
                out.tile_ids.push(id as u32);
                out.tile_versions.push(v);
                out.stamps
                    .extend_from_slice(&m.stamps[id * TILE_CELLS..(id + 1) * TILE_CELLS]);
            }
        }
        self.tiles_relayed += out.tile_ids.len() as u64;
        *done = (*done).max(m.version);
        out.uav_sightings.extend_from_slice(&m.uav_sightings);
        out.target_sightings.extend_from_slice(&m.target_sightings);
    }

    /// Tiles handed to receivers so far.
    pub fn tiles_relayed(&self) -> u64 {
        self.tiles_relayed
    }
}
