//! Grid cells, the 9 moves, and the sensing footprint.

use crate::config::{FovShape, MissionConfig};
use serde::{Deserialize, Serialize};

/// A grid cell, `x` in `[0, C_L)`, `y` in `[0, C_W)` (signed so that offsets may leave the grid).
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize, Default,
)]
pub struct Cell {
    /// Index along the grid length.
    pub x: i32,
    /// Index along the grid width.
    pub y: i32,
}

impl Cell {
    /// A cell from its coordinates.
    pub const fn new(x: i32, y: i32) -> Self {
        Self { x, y }
    }

    /// Squared Euclidean distance between cell indices (exact).
    pub fn dist2(self, other: Cell) -> i64 {
        let dx = i64::from(self.x - other.x);
        let dy = i64::from(self.y - other.y);
        dx * dx + dy * dy
    }

    /// Euclidean distance between cell indices.
    pub fn dist(self, other: Cell) -> f64 {
        (self.dist2(other) as f64).sqrt()
    }

    /// The cell moved by `(dx, dy)`.
    pub fn offset(self, dx: i32, dy: i32) -> Cell {
        Cell::new(self.x + dx, self.y + dy)
    }
}

/// Grid dimensions, with the row-major (`x` major) cell indexing every map uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Grid {
    /// C_L.
    pub length: i32,
    /// C_W.
    pub width: i32,
}

impl Grid {
    /// The grid of a (validated) configuration.
    pub fn of(cfg: &MissionConfig) -> Self {
        Self {
            length: cfg.grid_length as i32,
            width: cfg.grid_width as i32,
        }
    }

    /// Number of cells.
    pub fn cells(&self) -> usize {
        self.length as usize * self.width as usize
    }

    /// Whether `c` lies on the grid.
    pub fn contains(&self, c: Cell) -> bool {
        c.x >= 0 && c.y >= 0 && c.x < self.length && c.y < self.width
    }

    /// Flat index of an on-grid cell.
    pub fn index(&self, c: Cell) -> usize {
        debug_assert!(self.contains(c));
        c.x as usize * self.width as usize + c.y as usize
    }

    /// The cell of a flat index.
    pub fn cell(&self, index: usize) -> Cell {
        Cell::new(
            (index / self.width as usize) as i32,
            (index % self.width as usize) as i32,
        )
    }
}

/// One of the 9 moves. Index 0 is stay; 1..=8 are the neighbours in lexicographic `(dx, dy)`
/// order: (-1,-1), (-1,0), (-1,1), (0,-1), (0,1), (1,-1), (1,0), (1,1).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub struct Action(u8);

/// The moves of [`Action`] indices, in order.
pub const MOVES: [(i32, i32); 9] = [
    (0, 0),
    (-1, -1),
    (-1, 0),
    (-1, 1),
    (0, -1),
    (0, 1),
    (1, -1),
    (1, 0),
    (1, 1),
];

impl Action {
    /// Number of actions.
    pub const COUNT: usize = 9;
    /// Stay on the current cell.
    pub const STAY: Action = Action(0);

    /// The action with this index, if it is one of the 9.
    pub fn from_index(i: usize) -> Option<Action> {
        (i < Self::COUNT).then_some(Action(i as u8))
    }

    /// All 9 actions in index order.
    pub fn all() -> impl Iterator<Item = Action> {
        (0..Self::COUNT as u8).map(Action)
    }

    /// Index in `0..9`.
    pub fn index(self) -> usize {
        self.0 as usize
    }

    /// The cell offset of this move.
    pub fn delta(self) -> (i32, i32) {
        MOVES[self.0 as usize]
    }

    /// The action whose offset is `(dx, dy)`, each in `-1..=1`.
    pub fn from_delta(dx: i32, dy: i32) -> Option<Action> {
        MOVES
            .iter()
            .position(|&m| m == (dx, dy))
            .map(|i| Action(i as u8))
    }

    /// Where this move leads from `c` (possibly off the grid).
    pub fn apply(self, c: Cell) -> Cell {
        let (dx, dy) = self.delta();
        c.offset(dx, dy)
    }
}

/// The set of cell offsets a UAV senses, as one contiguous `dy` run per `dx` row.
#[derive(Clone, Debug, PartialEq)]
pub struct Footprint {
    /// Largest |dx| (and |dy|) in the footprint.
    pub radius: i32,
    /// `half_width[dx + radius]`: the run is `dy in -w..=w`; `-1` means an empty row.
    half_width: Vec<i32>,
}

impl Footprint {
    /// The FOV of a configuration (docs/model.md §1).
    pub fn of(cfg: &MissionConfig) -> Self {
        Self::new(cfg.fov, cfg.sensing_range)
    }

    /// Footprint of the given shape and range.
    pub fn new(shape: FovShape, range: f64) -> Self {
        let radius = range.floor() as i32;
        let half_width = (-radius..=radius)
            .map(|dx| match shape {
                FovShape::Square => radius,
                FovShape::Disc => {
                    let r2 = range * range;
                    let mut w = -1;
                    while f64::from((w + 1) * (w + 1) + dx * dx) <= r2 {
                        w += 1;
                    }
                    w
                }
            })
            .collect();
        Self { radius, half_width }
    }

    /// Whether the offset `(dx, dy)` is sensed.
    pub fn contains(&self, dx: i32, dy: i32) -> bool {
        dx.abs() <= self.radius && dy.abs() <= self.half_width[(dx + self.radius) as usize]
    }

    /// Whether `other` is in the FOV of a UAV at `centre`.
    pub fn covers(&self, centre: Cell, other: Cell) -> bool {
        self.contains(other.x - centre.x, other.y - centre.y)
    }

    /// Number of offsets (cells of the footprint on an unbounded grid).
    pub fn len(&self) -> usize {
        self.half_width
            .iter()
            .map(|&w| (2 * w + 1).max(0) as usize)
            .sum()
    }

    /// Whether the footprint is empty (never: the own cell is always sensed).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The footprint's runs around `centre` when all of it lies on the grid (no clipping):
    /// `(x, y_lo, y_hi)`, `y_hi` exclusive, in increasing `x`, an empty row (if any) with
    /// `y_lo > y_hi`; `None` when some cell of it is off the grid.
    pub fn interior_runs(
        &self,
        grid: Grid,
        centre: Cell,
    ) -> Option<impl Iterator<Item = (i32, i32, i32)> + '_> {
        // No half-width passes the radius, so the square of side 2r+1 bounds the footprint.
        let r = self.radius;
        let inside = centre.x >= r
            && centre.x + r < grid.length
            && centre.y >= r
            && centre.y + r < grid.width;
        inside.then(|| {
            self.half_width
                .iter()
                .zip(centre.x - r..)
                .map(move |(&w, x)| (x, centre.y - w, centre.y + w + 1))
        })
    }

    /// The on-grid runs of the footprint around `centre`: `(x, y_lo, y_hi)` with `y_hi`
    /// exclusive, in increasing `x`.
    pub fn runs(&self, grid: Grid, centre: Cell) -> impl Iterator<Item = (i32, i32, i32)> + '_ {
        // The rows on the grid, as a slice of half-widths: no per-row bounds checks.
        let first = (centre.x - self.radius).max(0);
        let end = (centre.x + self.radius + 1).min(grid.length).max(first);
        let rows =
            (first - centre.x + self.radius) as usize..(end - centre.x + self.radius) as usize;
        // A centre off the grid may leave no rows (and a range past the slice).
        self.half_width
            .get(rows)
            .unwrap_or_default()
            .iter()
            .zip(first..)
            .filter_map(move |(&w, x)| {
                let lo = (centre.y - w).max(0);
                let hi = (centre.y + w + 1).min(grid.width);
                (lo < hi).then_some((x, lo, hi))
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn disc_and_square_sizes_match_the_spec() {
        assert_eq!(Footprint::new(FovShape::Disc, 5.0).len(), 81);
        assert_eq!(Footprint::new(FovShape::Square, 5.0).len(), 121);
        assert_eq!(Footprint::new(FovShape::Disc, 0.0).len(), 1);
    }

    #[test]
    fn disc_contains_exactly_the_euclidean_ball() {
        let f = Footprint::new(FovShape::Disc, 5.0);
        for dx in -7..=7 {
            for dy in -7..=7 {
                assert_eq!(f.contains(dx, dy), dx * dx + dy * dy <= 25, "({dx},{dy})");
            }
        }
    }

    #[test]
    fn runs_are_clipped_to_the_grid() {
        let f = Footprint::new(FovShape::Disc, 5.0);
        let g = Grid {
            length: 50,
            width: 50,
        };
        let n: i32 = f.runs(g, Cell::new(0, 0)).map(|(_, lo, hi)| hi - lo).sum();
        // Quarter disc including the axes: cells with x,y >= 0 and x^2+y^2 <= 25.
        let expect = (0..=5)
            .flat_map(|x| (0..=5).map(move |y| (x, y)))
            .filter(|(x, y)| x * x + y * y <= 25)
            .count() as i32;
        assert_eq!(n, expect);
    }

    #[test]
    fn actions_round_trip_their_deltas() {
        for a in Action::all() {
            let (dx, dy) = a.delta();
            assert_eq!(Action::from_delta(dx, dy), Some(a));
        }
        assert_eq!(Action::from_index(9), None);
        assert_eq!(Action::STAY.delta(), (0, 0));
    }
}
