//! What the world tells one UAV each step: the one type that the agent, the policies and the
//! world share.

use crate::geometry::Cell;

/// What one UAV senses at one step (docs/model.md §2, step 4). Buffers are reused between steps.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Sensing {
    /// The step.
    pub step: u32,
    /// The UAV's own cell.
    pub cell: Cell,
    /// Targets whose cell is in the FOV: `(target id, cell)`.
    pub targets: Vec<(u16, Cell)>,
    /// Other UAVs whose cell is in the FOV: `(uav id, cell)`.
    pub uavs_in_fov: Vec<(u16, Cell)>,
    /// Other UAVs within communication range (`d < d_c`): `(uav id, cell)`.
    pub uavs_in_range: Vec<(u16, Cell)>,
}

impl Sensing {
    /// Empties the lists, keeping their buffers.
    pub fn clear(&mut self) {
        self.targets.clear();
        self.uavs_in_fov.clear();
        self.uavs_in_range.clear();
    }
}
