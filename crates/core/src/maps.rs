//! A UAV's observation-history maps as timestamps (docs/model.md §3), their tiles and deltas.
//!
//! - MC (cell recency) is a dense grid of `step + 1` (`0` = never observed), partitioned into
//!   [`TILE`] x [`TILE`] tiles. Each tile carries a version: the [`sense_version`] or
//!   [`merge_version`] of the step it last changed, so "tiles changed since version v" is a scan
//!   of a short array.
//! - MU and MT are sighting tables: for each UAV (or target) id and each of the last `window`
//!   steps, the cell where it was seen. An object is at one cell per step, so this holds exactly
//!   the "max step per (id, cell)" of docs/model.md §3.3 for every sighting young enough to
//!   matter.
//!
//! Everything merges by element-wise max, so merging is idempotent, commutative and
//! associative. [`MapDelta`] is the one way a UAV learns from a peer.

use crate::geometry::{Cell, Footprint, Grid};

/// Side of a map tile, in cells.
pub const TILE: i32 = 8;
/// Cells per tile (edge tiles are padded with `0`).
pub const TILE_CELLS: usize = (TILE * TILE) as usize;

/// Which cells of a tile a delta carries: bit `i` for cell `i` (row-major within the tile).
pub type CellMask = u64;

/// Every cell of a tile.
pub const ALL_CELLS: CellMask = CellMask::MAX >> (64 - TILE_CELLS);

const _: () = assert!(TILE_CELLS <= 64, "a tile's cells fit a CellMask");
const _: () = assert!(
    TILE_CELLS.is_multiple_of(8),
    "a tile's cells come in groups of 8 lanes"
);

/// Version of a change made by sensing at step `t`.
pub const fn sense_version(t: u32) -> u32 {
    2 * t + 1
}

/// Version of a change made by merging at step `t` (after that step's sensing).
pub const fn merge_version(t: u32) -> u32 {
    2 * t + 2
}

/// Dense "last step observed" grid stored as `step + 1`, with the running sum of the steps.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct StampGrid {
    grid: Grid,
    seen: Vec<u16>,
    step_sum: u64,
}

impl StampGrid {
    /// A grid where no cell has been observed.
    pub fn new(grid: Grid) -> Self {
        Self {
            grid,
            seen: vec![0; grid.cells()],
            step_sum: 0,
        }
    }

    /// The grid's dimensions.
    pub fn grid(&self) -> Grid {
        self.grid
    }

    /// Last step at which `c` was observed, `None` if never.
    pub fn last_seen(&self, c: Cell) -> Option<u32> {
        self.seen[self.grid.index(c)].checked_sub(1).map(u32::from)
    }

    /// The raw `step + 1` values, row-major.
    pub fn raw(&self) -> &[u16] {
        &self.seen
    }

    /// Sum over cells of the last observed step (never-observed cells count 0): the numerator
    /// of beta (eq. 5) and of the per-UAV beta_t(u) (eq. 33).
    pub fn step_sum(&self) -> u64 {
        self.step_sum
    }

    /// Marks every cell of the footprint around `centre` as observed at step `t`, calling
    /// `touched(x, y_lo, y_hi)` for each run. No stamp may be later than `t + 1` (checked in
    /// debug builds).
    pub fn observe(
        &mut self,
        footprint: &Footprint,
        centre: Cell,
        t: u32,
        touched: impl FnMut(i32, i32, i32),
    ) {
        observe_grids([self], footprint, centre, t, touched, |[seen], runs, v| {
            [stamp_windows(seen, runs, v)]
        });
    }

    /// [`Self::observe`] of this grid and of `also` (of the same shape) at once: one pass over
    /// the FOV's runs, the kernel stamping both (the in-process mission stamps its world's map
    /// and each agent's so).
    ///
    /// # Panics
    /// If the two grids differ in shape.
    pub fn observe_both(
        &mut self,
        also: &mut StampGrid,
        footprint: &Footprint,
        centre: Cell,
        t: u32,
        touched: impl FnMut(i32, i32, i32),
    ) {
        assert_eq!(self.grid, also.grid, "both grids of one shape");
        observe_grids(
            [self, also],
            footprint,
            centre,
            t,
            touched,
            |[a, b], runs, v| stamp_windows_pair(a, b, runs, v),
        );
    }

    /// Raises the cell at raw index `i` to at least `s`; whether it changed.
    #[inline]
    fn raise_cell(&mut self, i: usize, s: u16) -> bool {
        let d = &mut self.seen[i];
        if s <= *d {
            return false;
        }
        self.step_sum += u64::from(s - 1) - u64::from(d.saturating_sub(1));
        *d = s;
        true
    }

    /// Raises the cells from `start` on to at least `src` (raw `step + 1` values, element-wise);
    /// whether any changed.
    #[inline]
    fn raise_run(&mut self, start: usize, src: &[u16]) -> bool {
        let dst = &mut self.seen[start..start + src.len()];
        if !newer_run(src, dst) {
            return false;
        }
        let (mut before, mut after) = (0u64, 0u64);
        for (d, &s) in dst.iter_mut().zip(src) {
            before += u64::from(d.saturating_sub(1));
            *d = (*d).max(s);
            after += u64::from(d.saturating_sub(1));
        }
        self.step_sum += after - before;
        true
    }

    /// Raises the cells of `tile` to `src` at the same indices; whether any changed. With
    /// `saved`, the tile's cells as they stood are first copied there (at the same indices)
    /// if any changes; a full tile is copied in the same pass, whether it changes or not.
    #[inline]
    fn raise_rows(&mut self, src: &[u16], tile: TileRows, saved: Option<&mut [u16]>) -> bool {
        if tile.len == TILE_SIDE {
            let (changed, grow) = raise_tile_rows(
                &mut self.seen,
                src,
                saved,
                tile.start,
                tile.stride,
                tile.rows,
            );
            self.step_sum += grow;
            return changed;
        }
        if !self.is_raised_by(src, tile) {
            return false;
        }
        if let Some(saved) = saved {
            for row in tile.ranges() {
                copy_row(&mut saved[row.clone()], &self.seen[row]);
            }
        }
        for row in tile.ranges() {
            self.raise_run(row.start, &src[row]);
        }
        true
    }

    /// Whether [`Self::raise_rows`] would change a cell.
    #[inline]
    fn is_raised_by(&self, src: &[u16], tile: TileRows) -> bool {
        tile.ranges()
            .any(|row| newer_run(&src[row.clone()], &self.seen[row]))
    }
}

/// [`StampGrid::observe`] of `N` grids of one shape at once, `kernel` stamping the batched
/// runs into all of them ([`stamp_windows`] or [`stamp_windows_pair`]).
#[inline(always)]
fn observe_grids<const N: usize>(
    mut grids: [&mut StampGrid; N],
    footprint: &Footprint,
    centre: Cell,
    t: u32,
    mut touched: impl FnMut(i32, i32, i32),
    kernel: impl FnOnce([&mut [u16]; N], &[(usize, usize)], u16) -> [u64; N],
) {
    let v = (t + 1) as u16;
    let grid = grids[0].grid;
    let (w, size) = (grid.width as usize, grids[0].seen.len());
    // Every stored stamp is at most t + 1 (nothing is known from the future), so the max with
    // `v` is `v` and each sum changes by `v - 1` less the old values.
    let no_future = |grids: &[&mut StampGrid; N], start: usize, len: usize| {
        grids
            .iter()
            .all(|g| g.seen[start..start + len].iter().all(|&s| s <= v))
    };
    // Runs that fit a 16-lane window go to the kernel together (one sum for all).
    let mut batch = [(0usize, 0usize); BATCH];
    let (mut n, mut cells) = (0, 0u64);
    // A FOV wholly on the grid whose rows all fit the batch, with 16 lanes of room after its
    // last row's centre: no clipping and no per-row checks.
    let r = footprint.radius;
    let fits = || {
        let room = (centre.x + r) as usize * w + centre.y as usize + 1 + LANES;
        (2 * r as usize) < BATCH && room <= size
    };
    if let Some(runs) = footprint.interior_runs(grid, centre).filter(|_| fits()) {
        for (x, lo, hi) in runs {
            if lo < hi {
                let len = (hi - lo) as usize;
                batch[n] = (x as usize * w + lo as usize, len);
                n += 1;
                cells += len as u64;
                touched(x, lo, hi);
            }
        }
        debug_assert!(
            batch[..n]
                .iter()
                .all(|&(start, len)| len <= LANES && no_future(&grids, start, len)),
            "a stamp from the future"
        );
    } else {
        for (x, lo, hi) in footprint.runs(grid, centre) {
            let (start, len) = (x as usize * w + lo as usize, (hi - lo) as usize);
            debug_assert!(no_future(&grids, start, len), "a stamp from the future");
            if len <= LANES && start + LANES <= size && n < BATCH {
                batch[n] = (start, len);
                n += 1;
                cells += len as u64;
            } else {
                for g in grids.iter_mut() {
                    let old = stamp_run(&mut g.seen, start, len, v);
                    g.step_sum += len as u64 * u64::from(v - 1) - old;
                }
            }
            touched(x, lo, hi);
        }
    }
    let olds = kernel(grids.each_mut().map(|g| &mut g.seen[..]), &batch[..n], v);
    for (g, old) in grids.iter_mut().zip(olds) {
        g.step_sum += cells * u64::from(v - 1) - old;
    }
}

/// The on-grid rows of one tile in a row-major grid: `rows` runs of `len` cells, the first at
/// `start` and each `stride` cells after the one before.
#[derive(Clone, Copy, Debug)]
struct TileRows {
    start: usize,
    stride: usize,
    rows: usize,
    len: usize,
}

impl TileRows {
    /// Tile `id` of `layout`.
    #[inline]
    fn of(layout: TileLayout, id: usize) -> Self {
        let (x0, y0, nx, ny) = layout.extent(id);
        let stride = layout.grid.width as usize;
        Self {
            start: x0 as usize * stride + y0 as usize,
            stride,
            rows: nx as usize,
            len: ny as usize,
        }
    }

    /// The rows' index ranges.
    #[inline]
    fn ranges(self) -> impl Iterator<Item = std::ops::Range<usize>> {
        (0..self.rows).map(move |i| {
            let start = self.start + i * self.stride;
            start..start + self.len
        })
    }
}

/// Lanes of the stamp kernels' window.
const LANES: usize = 16;

/// Runs handed to [`stamp_windows`] at once: a FOV of radius up to 7 in one call.
const BATCH: usize = 15;

/// `MASKS[len]`: lane i all ones when i < len (a table lookup keeps the kernels branch-free).
const MASKS: [[u16; LANES]; LANES + 1] = {
    let mut m = [[0u16; LANES]; LANES + 1];
    let mut len = 0;
    while len <= LANES {
        let mut i = 0;
        while i < len {
            m[len][i] = u16::MAX;
            i += 1;
        }
        len += 1;
    }
    m
};

/// [`stamp_run`] for several runs `(start, len)`, each of at most 16 cells with 16 cells of
/// room, as 16-lane windows: sets their stamps to `v` and returns the sum of their old
/// `step + 1 - 1` values, summed in the lanes across the runs.
#[multiversion::multiversion(targets = "simd")]
fn stamp_windows(seen: &mut [u16], runs: &[(usize, usize)], v: u16) -> u64 {
    let [old] = stamp_windows_in([seen], runs, v);
    old
}

/// [`stamp_windows`] of the same runs in two grids of one size, in one pass.
#[multiversion::multiversion(targets = "simd")]
fn stamp_windows_pair(a: &mut [u16], b: &mut [u16], runs: &[(usize, usize)], v: u16) -> [u64; 2] {
    stamp_windows_in([a, b], runs, v)
}

/// [`stamp_windows`] of `N` grids (inlined into each version of its callers).
#[inline(always)]
fn stamp_windows_in<const N: usize>(
    seens: [&mut [u16]; N],
    runs: &[(usize, usize)],
    v: u16,
) -> [u64; N] {
    // While no lane's sum can pass 16 bits, the lanes sum in 16 bits: one vector, not two.
    if runs.len() * usize::from(v) <= usize::from(u16::MAX) {
        stamp_windows_into::<u16, N>(seens, runs, v)
    } else {
        stamp_windows_into::<u32, N>(seens, runs, v)
    }
}

/// [`stamp_windows_in`] with lane sums of type `A`.
#[inline(always)]
fn stamp_windows_into<A, const N: usize>(
    seens: [&mut [u16]; N],
    runs: &[(usize, usize)],
    v: u16,
) -> [u64; N]
where
    A: Copy + Default + From<u16> + std::ops::AddAssign + Into<u64>,
{
    let mut old = [[A::default(); LANES]; N];
    for &(start, len) in runs {
        let mask = &MASKS[len];
        // Grid by grid, unrolled (N is 1 or 2), each window one vector.
        for g in 0..N {
            stamp_window(&mut seens[g][start..start + LANES], mask, v, &mut old[g]);
        }
    }
    old.map(|o| o.iter().map(|&x| x.into()).sum())
}

/// One run's 16-lane window: the lanes in `mask` set to `v`, their old `step + 1 - 1` values
/// added to `old`.
#[inline(always)]
fn stamp_window<A>(window: &mut [u16], mask: &[u16; LANES], v: u16, old: &mut [A; LANES])
where
    A: Copy + From<u16> + std::ops::AddAssign,
{
    let window: &mut [u16; LANES] = window.try_into().expect("16 lanes");
    for i in 0..LANES {
        let (s, m) = (window[i], mask[i]);
        old[i] += A::from(s.saturating_sub(1) & m);
        window[i] = (v & m) | (s & !m);
    }
}

/// Sets the `len` stamps from `start` on to `v` and returns the sum of their old
/// `step + 1 - 1` values (0 for never-observed cells). A run of at most 16 cells with 16 cells
/// of room is done as one 16-lane window (the lanes past the run keep their values), so that
/// a FOV row is a few vector instructions; compiled for each SIMD instruction set and picked
/// at run time.
#[multiversion::multiversion(targets = "simd")]
fn stamp_run(seen: &mut [u16], start: usize, len: usize, v: u16) -> u64 {
    if len <= LANES && start + LANES <= seen.len() {
        let window: &mut [u16; LANES] = (&mut seen[start..start + LANES])
            .try_into()
            .expect("16 lanes");
        let mask = &MASKS[len];
        let mut old = 0u32;
        for (s, &m) in window.iter_mut().zip(mask) {
            old += u32::from(s.saturating_sub(1) & m);
            *s = (v & m) | (*s & !m);
        }
        return u64::from(old);
    }
    let run = &mut seen[start..start + len];
    let old = run.iter().map(|&s| u64::from(s.saturating_sub(1))).sum();
    run.fill(v);
    old
}

/// A tile row's cells.
const TILE_SIDE: usize = TILE as usize;

/// Whether some element of `src` is above `dst`'s (equal lengths); a tile row at a time
/// without an early exit, so that it compiles to vector compares.
#[inline]
fn newer_run(src: &[u16], dst: &[u16]) -> bool {
    if let (Ok(s), Ok(d)) = (
        <&[u16; TILE_SIDE]>::try_from(src),
        <&[u16; TILE_SIDE]>::try_from(dst),
    ) {
        let mut newer = false;
        for i in 0..TILE_SIDE {
            newer |= s[i] > d[i];
        }
        return newer;
    }
    src.iter().zip(dst).any(|(s, d)| s > d)
}

/// Copies a tile row (equal lengths); a full one is one 16-byte move, not a call of memcpy.
#[inline]
fn copy_row(to: &mut [u16], from: &[u16]) {
    if let (Ok(t), Ok(f)) = (
        <&mut [u16; TILE_SIDE]>::try_from(&mut *to),
        <&[u16; TILE_SIDE]>::try_from(from),
    ) {
        *t = *f;
        return;
    }
    to.copy_from_slice(from);
}

/// Raises `rows` full tile rows of `dst` (the first at `start`, then every `stride`) to `src`
/// at the same indices, lane by lane, first copying each row into `saved` if given: whether a
/// cell changed, and how much the sum of the cells' `step + 1 - 1` values (0 for
/// never-observed cells) grew. Compiled for each SIMD instruction set and picked at run time.
#[multiversion::multiversion(targets = "simd")]
fn raise_tile_rows(
    dst: &mut [u16],
    src: &[u16],
    mut saved: Option<&mut [u16]>,
    start: usize,
    stride: usize,
    rows: usize,
) -> (bool, u64) {
    // Per-lane accumulators across the rows: one horizontal reduction at the end.
    let (mut changed, mut grow) = ([0u16; TILE_SIDE], [0u32; TILE_SIDE]);
    for row in (0..rows).map(|i| start + i * stride) {
        let d: &mut [u16; TILE_SIDE] = (&mut dst[row..row + TILE_SIDE]).try_into().expect("a row");
        if let Some(saved) = saved.as_deref_mut() {
            copy_row(&mut saved[row..row + TILE_SIDE], d);
        }
        let s: &[u16; TILE_SIDE] = src[row..row + TILE_SIDE].try_into().expect("a row");
        for i in 0..TILE_SIDE {
            let n = d[i].max(s[i]);
            changed[i] |= n ^ d[i];
            // n >= d: (n - 1)+ - (d - 1)+ is n - d, less one where d = 0 < n.
            grow[i] += u32::from(n - d[i]) - u32::from(d[i] == 0 && n != 0);
            d[i] = n;
        }
    }
    (
        changed.iter().fold(0, |a, &c| a | c) != 0,
        grow.iter().map(|&g| u64::from(g)).sum(),
    )
}

/// How a grid is cut into tiles: tile `id = tx * tiles_y + ty` covers
/// `x in [tx*TILE, tx*TILE+TILE)`, `y in [ty*TILE, ty*TILE+TILE)`, cells in row-major order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TileLayout {
    grid: Grid,
    tiles_x: i32,
    tiles_y: i32,
}

impl TileLayout {
    /// The tiling of `grid`.
    pub fn new(grid: Grid) -> Self {
        Self {
            grid,
            tiles_x: (grid.length + TILE - 1) / TILE,
            tiles_y: (grid.width + TILE - 1) / TILE,
        }
    }

    /// Number of tiles.
    pub fn count(&self) -> usize {
        (self.tiles_x * self.tiles_y) as usize
    }

    /// The tile holding cell `(x, y)`.
    #[inline]
    pub fn tile_of(&self, x: i32, y: i32) -> usize {
        ((x / TILE) * self.tiles_y + y / TILE) as usize
    }

    /// Origin cell and on-grid extent `(x0, y0, nx, ny)` of tile `id`.
    #[inline]
    pub fn extent(&self, id: usize) -> (i32, i32, i32, i32) {
        let tx = id as i32 / self.tiles_y;
        let ty = id as i32 % self.tiles_y;
        let (x0, y0) = (tx * TILE, ty * TILE);
        (
            x0,
            y0,
            TILE.min(self.grid.length - x0),
            TILE.min(self.grid.width - y0),
        )
    }

    /// Copies tile `id` of a row-major grid into `out` (`TILE_CELLS` long, padded with 0).
    pub fn gather(&self, id: usize, grid_values: &[u16], out: &mut [u16]) {
        let (x0, y0, nx, ny) = self.extent(id);
        let w = self.grid.width as usize;
        out.fill(0);
        for dx in 0..nx as usize {
            let src = (x0 as usize + dx) * w + y0 as usize;
            out[dx * TILE as usize..dx * TILE as usize + ny as usize]
                .copy_from_slice(&grid_values[src..src + ny as usize]);
        }
    }
}

/// One sighting: object `id` (a UAV or a target) was at `cell` at `step`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Sighting {
    /// UAV or target id.
    pub id: u16,
    /// The step of the sighting.
    pub step: u32,
    /// Where the object was.
    pub cell: Cell,
}

/// For each of the last `window` steps and each id, where the object was seen (if it was).
///
/// Stored step-major: row `step % window` holds one step's sightings as an occupancy bitmask
/// over ids plus their cells, and the version of its last change, so that reading the live
/// sightings touches only occupied entries and a delta carries only the rows that changed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SightingTable {
    ids: usize,
    window: u32,
    words: usize,
    /// Per row: `step + 1` of the step it holds, 0 when empty.
    row_step: Vec<u32>,
    /// Per row: version of its last change.
    row_version: Vec<u32>,
    /// `rows x words` occupancy bits.
    occupied: Vec<u64>,
    /// `rows x ids` cells.
    cells: Vec<Cell>,
}

impl SightingTable {
    /// An empty table for `ids` objects remembering `window` steps.
    pub fn new(ids: usize, window: u32) -> Self {
        let words = ids.div_ceil(64).max(1);
        let rows = window as usize;
        Self {
            ids,
            window,
            words,
            row_step: vec![0; rows],
            row_version: vec![0; rows],
            occupied: vec![0; rows * words],
            cells: vec![Cell::default(); rows * ids],
        }
    }

    /// Number of ids the table holds.
    pub fn ids(&self) -> usize {
        self.ids
    }

    /// Steps the table remembers.
    pub fn window(&self) -> u32 {
        self.window
    }

    /// Whether recording `s` would change nothing: its row holds a later step, or this step
    /// with `s.id` at `s.cell` or a larger cell (the rule of [`Self::record`]).
    #[inline]
    pub fn covers(&self, s: Sighting) -> bool {
        let r = (s.step % self.window) as usize;
        let step1 = s.step + 1;
        if self.row_step[r] != step1 {
            return self.row_step[r] > step1;
        }
        let id = s.id as usize;
        self.occupied[r * self.words + id / 64] >> (id % 64) & 1 == 1
            && s.cell <= self.cells[r * self.ids + id]
    }

    /// Records a sighting, marking its row with `version` if it changed anything. A row keeps
    /// the newest step it has seen; for one (id, step) the larger cell wins, so that the table
    /// is a lattice even for inconsistent input. The id must be below [`Self::ids`].
    #[inline]
    pub fn record(&mut self, s: Sighting, version: u32) -> bool {
        let r = (s.step % self.window) as usize;
        let step1 = s.step + 1;
        if self.row_step[r] > step1 {
            return false;
        }
        if self.row_step[r] < step1 {
            self.row_step[r] = step1;
            self.occupied[r * self.words..(r + 1) * self.words].fill(0);
        }
        let id = s.id as usize;
        let word = &mut self.occupied[r * self.words + id / 64];
        let bit = 1u64 << (id % 64);
        let cell = &mut self.cells[r * self.ids + id];
        if *word & bit == 0 {
            *word |= bit;
            *cell = s.cell;
        } else if s.cell > *cell {
            *cell = s.cell;
        } else {
            return false;
        }
        self.row_version[r] = version;
        true
    }

    /// Rows live at step `t`, newest first: `(row, step)`.
    fn live_rows(&self, t: u32) -> impl Iterator<Item = (usize, u32)> + '_ {
        (0..self.window.min(t + 1)).filter_map(move |age| {
            let step = t - age;
            let r = (step % self.window) as usize;
            (self.row_step[r] == step + 1).then_some((r, step))
        })
    }

    fn row(&self, r: usize, step: u32) -> impl Iterator<Item = Sighting> + '_ {
        let words = &self.occupied[r * self.words..(r + 1) * self.words];
        words.iter().enumerate().flat_map(move |(w, &bits)| {
            let mut bits = bits;
            std::iter::from_fn(move || {
                (bits != 0).then(|| {
                    let b = bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    let id = w * 64 + b;
                    Sighting {
                        id: id as u16,
                        step,
                        cell: self.cells[r * self.ids + id],
                    }
                })
            })
        })
    }

    /// Calls `f` with every sighting live at step `t` in the rows changed after version
    /// `since` (0: every live row), newest step first. The internal-iteration form of
    /// [`Self::live`] for hot paths: no per-row division, no nested iterator adapters.
    #[inline]
    pub fn for_each_changed(&self, since: u32, t: u32, f: impl FnMut(Sighting)) {
        self.for_each_changed_where(since, t, |_| true, f);
    }

    /// [`Self::for_each_changed`] for the rows whose version `keep` accepts.
    #[inline]
    pub fn for_each_changed_where(
        &self,
        since: u32,
        t: u32,
        keep: impl Fn(u32) -> bool,
        f: impl FnMut(Sighting),
    ) {
        self.for_each_in_rows(since, t, self.window, keep, f);
    }

    /// Calls `f` with every sighting younger than `ages` steps at step `t` (of age
    /// `0..ages.min(window)`), newest step first: what a decay period of `ages` can read.
    #[inline]
    pub fn for_each_younger(&self, t: u32, ages: u32, f: impl FnMut(Sighting)) {
        self.for_each_in_rows(0, t, ages.min(self.window), |_| true, f);
    }

    /// The live rows of age below `ages` changed after `since` whose version `keep` accepts.
    #[inline]
    fn for_each_in_rows(
        &self,
        since: u32,
        t: u32,
        ages: u32,
        keep: impl Fn(u32) -> bool,
        f: impl FnMut(Sighting),
    ) {
        rows_of(|_| self, self.window, since, t, ages, keep, f);
    }

    /// [`Self::for_each_changed`] as the table stood before the merges of version `merged`:
    /// a row that such a merge changed is read from `saved` ([`Self::record_saving`]).
    #[inline]
    pub fn for_each_changed_before(
        &self,
        saved: &SightingTable,
        merged: u32,
        since: u32,
        t: u32,
        f: impl FnMut(Sighting),
    ) {
        let pick = |r: usize| {
            if self.row_version[r] == merged {
                saved
            } else {
                self
            }
        };
        rows_of(pick, self.window, since, t, self.window, |_| true, f);
    }

    /// [`Self::record`], first copying the row into `saved` if this is the first change of
    /// version `version` to it (so that `saved` holds it as it stood before).
    #[inline]
    pub fn record_saving(&mut self, s: Sighting, version: u32, saved: &mut SightingTable) -> bool {
        if self.covers(s) {
            return false;
        }
        let r = (s.step % self.window) as usize;
        if self.row_version[r] != version {
            saved.row_step[r] = self.row_step[r];
            saved.row_version[r] = self.row_version[r];
            let words = r * self.words..(r + 1) * self.words;
            saved.occupied[words.clone()].copy_from_slice(&self.occupied[words]);
            let cells = r * self.ids..(r + 1) * self.ids;
            saved.cells[cells.clone()].copy_from_slice(&self.cells[cells]);
        }
        self.record(s, version)
    }

    /// The sightings still inside the window at step `t` (age `t - step < window`), newest
    /// step first.
    pub fn live(&self, t: u32) -> impl Iterator<Item = Sighting> + '_ {
        self.live_rows(t)
            .flat_map(move |(r, step)| self.row(r, step))
    }

    /// The newest live sighting of `id` at step `t`.
    pub fn newest(&self, id: u16, t: u32) -> Option<Sighting> {
        let id = id as usize;
        self.live_rows(t).find_map(|(r, step)| {
            (self.occupied[r * self.words + id / 64] >> (id % 64) & 1 == 1).then(|| Sighting {
                id: id as u16,
                step,
                cell: self.cells[r * self.ids + id],
            })
        })
    }
}

/// Calls `f` with every sighting of the live rows of age below `ages` at step `t` changed
/// after `since` whose version `keep` accepts, newest step first, each row `r` read from
/// the table `pick(r)` (a table, or its saved copy, of one shape with `window` rows).
#[inline]
fn rows_of<'a>(
    pick: impl Fn(usize) -> &'a SightingTable,
    window: u32,
    since: u32,
    t: u32,
    ages: u32,
    keep: impl Fn(u32) -> bool,
    mut f: impl FnMut(Sighting),
) {
    let rows = ages.min(window).min(t + 1);
    let mut r = (t % window) as usize;
    for age in 0..rows {
        let step = t - age;
        let table = pick(r);
        if table.row_step[r] == step + 1
            && table.row_version[r] > since
            && keep(table.row_version[r])
        {
            let words = &table.occupied[r * table.words..(r + 1) * table.words];
            for (w, &bits) in words.iter().enumerate() {
                let mut bits = bits;
                while bits != 0 {
                    let id = w * 64 + bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    f(Sighting {
                        id: id as u16,
                        step,
                        cell: table.cells[r * table.ids + id],
                    });
                }
            }
        }
        r = if r == 0 { window as usize - 1 } else { r - 1 };
    }
}

/// Decayed value `max(0, 1 - age / period)` of a sighting (eqs. 14-15, 18-19), computed from
/// integer steps so that it carries no float residue.
#[inline]
pub fn decayed(t: u32, step: u32, period: u32) -> f32 {
    let age = t.saturating_sub(step);
    if age >= period {
        0.0
    } else {
        (period - age) as f32 / period as f32
    }
}

/// What a UAV knows of the world: MC with tiles, MU and MT sighting tables.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Knowledge {
    layout: TileLayout,
    cells: StampGrid,
    tile_version: Vec<u32>,
    uavs: SightingTable,
    targets: SightingTable,
}

/// Of one UAV's [`Knowledge`], the tiles (version and stamps) and sighting rows as they
/// stood before the merges of the current step, for those the step's merges changed: a tile
/// or row is valid here exactly when its live version is this step's merge version
/// ([`Knowledge::merge_peer`]). Nothing is cleared between steps.
#[derive(Clone, Debug)]
pub struct PreMerge {
    tile_version: Vec<u32>,
    /// Row-major like [`StampGrid::raw`]; only the saved tiles' cells are meaningful.
    stamps: Vec<u16>,
    uavs: SightingTable,
    targets: SightingTable,
}

/// Why a delta was refused (it is then not applied at all).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum DeltaError {
    /// The flat tile arrays disagree in length.
    #[error("delta has {ids} tile ids, {masks} cell masks and {stamps} stamps (need one mask per tile, within {ALL_CELLS:#x}, and one stamp per cell a mask selects, {cells} in all)")]
    Shape {
        /// Tile ids.
        ids: usize,
        /// Cell masks.
        masks: usize,
        /// Stamps.
        stamps: usize,
        /// Cells the masks select.
        cells: usize,
    },
    /// A tile id beyond the grid's tiling.
    #[error("tile id {id} out of range 0..{count}")]
    TileId {
        /// The id given.
        id: u32,
        /// Number of tiles.
        count: usize,
    },
    /// A stamp later than the step the delta claims.
    #[error("stamp {stamp} is later than step {step} + 1")]
    Stamp {
        /// The raw stamp.
        stamp: u16,
        /// The delta's step.
        step: u32,
    },
    /// A delta from a step the receiver has not reached.
    #[error("delta of step {step} received at step {now}")]
    Future {
        /// The delta's step.
        step: u32,
        /// The receiver's step.
        now: u32,
    },
    /// A sender id that is not one of the mission's UAVs.
    #[error("sender {id} is not a UAV of this mission (0..{uavs})")]
    Sender {
        /// The id given.
        id: u16,
        /// Number of UAVs.
        uavs: usize,
    },
    /// A sighting with an unknown id, a cell off the grid or a step after the delta's.
    #[error("sighting {0:?} is out of range")]
    Sighting(Sighting),
}

/// The part of a UAV's knowledge sent to a peer: cells of MC tiles with the tiles' versions,
/// plus live sightings. Buffers are reused between steps.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct MapDelta {
    /// The UAV whose knowledge this is.
    pub from: u16,
    /// The step at which it was taken.
    pub step: u32,
    /// Highest tile version of the sender at that time.
    pub version: u32,
    /// Ids of the tiles included.
    pub tile_ids: Vec<u32>,
    /// Which cells of each included tile follow in `stamps`.
    pub tile_masks: Vec<CellMask>,
    /// The raw stamps (`step + 1`) of the selected cells, tile after tile, in cell order
    /// (row-major within the tile).
    pub stamps: Vec<u16>,
    /// Live MU sightings (other UAVs).
    pub uav_sightings: Vec<Sighting>,
    /// Live MT sightings (targets).
    pub target_sightings: Vec<Sighting>,
}

impl MapDelta {
    /// Empties the delta, keeping its buffers.
    pub fn clear(&mut self) {
        self.tile_ids.clear();
        self.tile_masks.clear();
        self.stamps.clear();
        self.uav_sightings.clear();
        self.target_sightings.clear();
    }

    /// Appends tile `id` with the cells of `tile` (its `TILE_CELLS` stamps) that `mask`
    /// selects.
    pub fn push_tile(&mut self, id: u32, mask: CellMask, tile: &[u16]) {
        self.tile_ids.push(id);
        self.tile_masks.push(mask);
        if mask == ALL_CELLS {
            self.stamps.extend_from_slice(&tile[..TILE_CELLS]);
            return;
        }
        let start = self.stamps.len();
        self.stamps.resize(start + mask.count_ones() as usize, 0);
        let mut out = self.stamps[start..].iter_mut();
        for_each_cell(mask, |c| {
            *out.next().expect("one slot per selected cell") = tile[c];
        });
    }

    /// Every included tile: its id, mask and the stamps of its selected cells, for a delta
    /// whose shape [`check_delta`] accepts.
    pub fn tiles(&self) -> impl Iterator<Item = (usize, CellMask, &[u16])> + '_ {
        let mut at = 0;
        self.tile_ids
            .iter()
            .zip(&self.tile_masks)
            .map(move |(&id, &mask)| {
                let n = mask.count_ones() as usize;
                let stamps = &self.stamps[at..at + n];
                at += n;
                (id as usize, mask, stamps)
            })
    }
}

/// Calls `f` with the index of every cell `mask` selects, in order.
#[inline]
pub fn for_each_cell(mask: CellMask, mut f: impl FnMut(usize)) {
    let mut bits = mask;
    while bits != 0 {
        f(bits.trailing_zeros() as usize);
        bits &= bits - 1;
    }
}

/// The cells of a tile where `theirs` is newer than `known` (both `TILE_CELLS` stamps).
/// Compiled for each SIMD instruction set and picked at run time: eight lanes are compared at
/// a time into bytes of 0 or 1, which one multiplication gathers into eight mask bits.
#[multiversion::multiversion(targets = "simd")]
pub fn newer_cells(theirs: &[u16], known: &[u16]) -> CellMask {
    // Byte i (0 or 1) of a u64 times this lands at bit 56 + i, and no two products overlap.
    const GATHER: u64 = 0x0102_0408_1020_4080;
    let mut mask: CellMask = 0;
    for (k, (s, r)) in theirs[..TILE_CELLS]
        .chunks_exact(8)
        .zip(known[..TILE_CELLS].chunks_exact(8))
        .enumerate()
    {
        let mut bytes = [0u8; 8];
        for ((b, s), r) in bytes.iter_mut().zip(s).zip(r) {
            *b = u8::from(s > r);
        }
        let bits = u64::from_le_bytes(bytes).wrapping_mul(GATHER) >> 56;
        mask |= bits << (8 * k);
    }
    mask
}

/// Raises `dst` to at least `src`, element-wise (equal lengths); whether any element changed.
#[multiversion::multiversion(targets = "simd")]
pub fn raise_stamps(dst: &mut [u16], src: &[u16]) -> bool {
    debug_assert_eq!(dst.len(), src.len(), "one stamp per element");
    let mut changed = 0u16;
    for (d, &s) in dst.iter_mut().zip(src) {
        changed |= u16::from(s > *d);
        *d = (*d).max(s);
    }
    changed != 0
}

/// Checks a delta against a tiling, the numbers of UAV and target ids and the receiver's step
/// `now`: no step after `now`, array shapes, tile ids, stamps no later than the delta's step,
/// sightings with known ids, on-grid cells and no later than the delta's step.
pub fn check_delta(
    d: &MapDelta,
    layout: TileLayout,
    uav_ids: usize,
    target_ids: usize,
    now: u32,
) -> Result<(), DeltaError> {
    if d.step > now {
        return Err(DeltaError::Future { step: d.step, now });
    }
    let n = d.tile_ids.len();
    let cells: usize = d.tile_masks.iter().map(|m| m.count_ones() as usize).sum();
    if d.tile_masks.len() != n
        || d.stamps.len() != cells
        || d.tile_masks
            .iter()
            .any(|&m| u128::from(m) >> TILE_CELLS != 0)
    {
        return Err(DeltaError::Shape {
            ids: n,
            masks: d.tile_masks.len(),
            stamps: d.stamps.len(),
            cells,
        });
    }
    let count = layout.count();
    if let Some(&id) = d.tile_ids.iter().find(|&&id| id as usize >= count) {
        return Err(DeltaError::TileId { id, count });
    }
    let max_stamp = d.step.saturating_add(1).min(u32::from(u16::MAX)) as u16;
    if let Some(&stamp) = d.stamps.iter().find(|&&s| s > max_stamp) {
        return Err(DeltaError::Stamp {
            stamp,
            step: d.step,
        });
    }
    let bad = |s: &Sighting, ids: usize| {
        s.id as usize >= ids || !layout.grid.contains(s.cell) || s.step > d.step
    };
    if let Some(s) = d.uav_sightings.iter().find(|s| bad(s, uav_ids)) {
        return Err(DeltaError::Sighting(*s));
    }
    if let Some(s) = d.target_sightings.iter().find(|s| bad(s, target_ids)) {
        return Err(DeltaError::Sighting(*s));
    }
    Ok(())
}

impl Knowledge {
    /// Empty maps for a grid, `uavs` UAV ids and `targets` target ids, remembering sightings
    /// for `window` steps.
    pub fn new(grid: Grid, uavs: usize, targets: usize, window: u32) -> Self {
        let layout = TileLayout::new(grid);
        Self {
            layout,
            cells: StampGrid::new(grid),
            tile_version: vec![0; layout.count()],
            uavs: SightingTable::new(uavs, window),
            targets: SightingTable::new(targets, window),
        }
    }

    /// MC as a stamp grid.
    pub fn cells(&self) -> &StampGrid {
        &self.cells
    }

    /// MU sightings.
    pub fn uavs(&self) -> &SightingTable {
        &self.uavs
    }

    /// MT sightings.
    pub fn targets(&self) -> &SightingTable {
        &self.targets
    }

    /// The tiling of MC.
    pub fn layout(&self) -> TileLayout {
        self.layout
    }

    /// Version of each tile.
    pub fn tile_versions(&self) -> &[u32] {
        &self.tile_version
    }

    /// Highest tile version.
    pub fn version(&self) -> u32 {
        self.tile_version.iter().copied().max().unwrap_or(0)
    }

    /// Records the FOV around `centre` as observed at step `t` (sensing).
    pub fn observe_fov(&mut self, footprint: &Footprint, centre: Cell, t: u32) {
        self.observe_fov_also(None, footprint, centre, t);
    }

    /// [`Self::observe_fov`], stamping the same FOV into `also` (a map of the same grid) in
    /// the same pass when given: the in-process mission's world map.
    pub fn observe_fov_also(
        &mut self,
        also: Option<&mut StampGrid>,
        footprint: &Footprint,
        centre: Cell,
        t: u32,
    ) {
        let layout = self.layout;
        let versions = &mut self.tile_version;
        let v = sense_version(t);
        let (tile, tiles_y) = (TILE as u32, layout.tiles_y as usize);
        let touched = |x: i32, lo: i32, hi: i32| {
            // On-grid runs: non-negative, so the tile indices are shifts.
            let row = (x as u32 / tile) as usize * tiles_y;
            let (first, last) = (
                (lo as u32 / tile) as usize,
                ((hi - 1) as u32 / tile) as usize,
            );
            for ty in first..=last {
                versions[row + ty] = v;
            }
        };
        match also {
            Some(also) => self.cells.observe_both(also, footprint, centre, t, touched),
            None => self.cells.observe(footprint, centre, t, touched),
        }
    }

    /// Records that UAV `id` was at `cell` at step `t` (sensing).
    pub fn record_uav(&mut self, id: u16, cell: Cell, t: u32) {
        self.uavs
            .record(Sighting { id, step: t, cell }, sense_version(t));
    }

    /// Records that target `id` was at `cell` at step `t` (sensing).
    pub fn record_target(&mut self, id: u16, cell: Cell, t: u32) {
        self.targets
            .record(Sighting { id, step: t, cell }, sense_version(t));
    }

    /// Writes into `out` the tiles (every cell) and the sighting rows with a version above
    /// `since` (the sightings live at step `t`).
    pub fn delta_since(&self, from: u16, since: u32, t: u32, out: &mut MapDelta) {
        self.delta_where(from, since, t, out, |_| true, 0);
    }

    /// What sensing changed since version `since` (the version of the last publish, after
    /// that step's sensing): tiles and sighting rows last changed by sensing (a sense
    /// version), and of those tiles the cells observed after that step. What a UAV publishes;
    /// the relay learns what it merged from the deliveries it acknowledges.
    pub fn sensed_since(&self, from: u16, since: u32, t: u32, out: &mut MapDelta) {
        // The last publish followed the sensing of step p = (since - 1) / 2; a cell observed
        // since carries a stamp of at least p + 2 (merges of that step brought at most p + 1).
        let newer = if since == 0 { 1 } else { (since - 1) / 2 + 2 };
        let newer = newer.min(u32::from(u16::MAX)) as u16;
        self.delta_where(from, since, t, out, |v| v % 2 == 1, newer);
    }

    /// [`Self::sensed_since`] for a UAV whose sensing at step `t` observed `footprint` around
    /// `centre` (its [`Self::observe_fov`] of the step). When the last publish was at step
    /// `t - 1`, the cells it selects are exactly that FOV's (no merge has brought a stamp of
    /// `t + 1`), so the tiles' masks come from the FOV's runs instead of a scan of the tiles;
    /// otherwise, and for a FOV wider than 64 tiles, it is [`Self::sensed_since`]. Debug
    /// builds check that both give the same delta.
    pub fn sensed_fov_since(
        &self,
        from: u16,
        since: u32,
        t: u32,
        footprint: &Footprint,
        centre: Cell,
        out: &mut MapDelta,
    ) {
        if since == 0
            || since != sense_version(t.wrapping_sub(1))
            || !self.fov_masks(footprint, centre, t, out)
        {
            self.sensed_since(from, since, t, out);
            return;
        }
        out.from = from;
        out.step = t;
        // The FOV's tiles carry this step's sense version, and no merge of step t came yet.
        out.version = sense_version(t);
        // Sensing at t records sightings of step t only: of the rows, only step t's can carry
        // a sense version above the last publish's.
        let keep = |v: u32| v % 2 == 1;
        self.uavs
            .for_each_in_rows(since, t, 1, keep, |s| out.uav_sightings.push(s));
        self.targets
            .for_each_in_rows(since, t, 1, keep, |s| out.target_sightings.push(s));
        debug_assert_eq!(
            {
                let mut slow = MapDelta::default();
                self.sensed_since(from, since, t, &mut slow);
                slow
            },
            *out,
            "the FOV's delta is the scan's"
        );
    }

    /// Clears `out` and writes the tiles of the FOV around `centre` in id order, each with the
    /// mask of its FOV cells and their stamps (`t + 1`); false (and `out` to be rewritten) if
    /// a band of tiles is wider than 64.
    fn fov_masks(&self, footprint: &Footprint, centre: Cell, t: u32, out: &mut MapDelta) -> bool {
        out.clear();
        let stamp = (t + 1).min(u32::from(u16::MAX)) as u16;
        let tiles_y = self.layout.tiles_y as usize;
        // Tile columns from `first_ty` on: every run starts at or after this column.
        let first_ty = ((centre.y - footprint.radius).max(0) / TILE) as usize;
        let mut band = [0 as CellMask; 64];
        let (mut tx, mut last_ty) = (-1i32, 0usize);
        let flush = |tx: i32, last_ty: usize, band: &mut [CellMask; 64], out: &mut MapDelta| {
            for ty in first_ty..=last_ty {
                let mask = std::mem::take(&mut band[ty - first_ty]);
                if mask != 0 {
                    out.tile_ids.push((tx as usize * tiles_y + ty) as u32);
                    out.tile_masks.push(mask);
                    let n = out.stamps.len() + mask.count_ones() as usize;
                    out.stamps.resize(n, stamp);
                }
            }
        };
        for (x, lo, hi) in footprint.runs(self.layout.grid, centre) {
            if x / TILE != tx {
                if tx >= 0 {
                    flush(tx, last_ty, &mut band, out);
                }
                (tx, last_ty) = (x / TILE, first_ty);
            }
            let row = (x % TILE * TILE) as u32;
            let mut y = lo;
            while y < hi {
                let ty = (y / TILE) as usize;
                if ty - first_ty >= band.len() {
                    return false;
                }
                let end = hi.min((ty as i32 + 1) * TILE);
                let run: CellMask = (1 << (end - y)) - 1;
                band[ty - first_ty] |= run << (row + (y % TILE) as u32);
                last_ty = last_ty.max(ty);
                y = end;
            }
        }
        if tx >= 0 {
            flush(tx, last_ty, &mut band, out);
        }
        true
    }

    /// The tiles and rows with a version above `since` that `keep` accepts; of each tile the
    /// cells with a stamp of at least `newer`.
    fn delta_where(
        &self,
        from: u16,
        since: u32,
        t: u32,
        out: &mut MapDelta,
        keep: impl Fn(u32) -> bool + Copy,
        newer: u16,
    ) {
        out.clear();
        out.from = from;
        out.step = t;
        out.version = self.version();
        let mut tile = [0u16; TILE_CELLS];
        let (raw, w, side) = (
            self.cells.raw(),
            self.cells.grid().width as usize,
            TILE as usize,
        );
        for (id, &v) in self.tile_version.iter().enumerate() {
            if v <= since || !keep(v) {
                continue;
            }
            if newer == 0 {
                self.layout.gather(id, raw, &mut tile);
                out.push_tile(id as u32, ALL_CELLS, &tile);
                continue;
            }
            // One pass over the tile's rows: the mask and the stamps of the cells it selects.
            let (x0, y0, nx, ny) = self.layout.extent(id);
            let (x0, y0) = (x0 as usize, y0 as usize);
            let mut mask: CellMask = 0;
            let start = out.stamps.len();
            for dx in 0..nx as usize {
                let row = &raw[(x0 + dx) * w + y0..(x0 + dx) * w + y0 + ny as usize];
                for (dy, &s) in row.iter().enumerate() {
                    if s >= newer {
                        mask |= 1 << (dx * side + dy);
                        out.stamps.push(s);
                    }
                }
            }
            if mask != 0 {
                out.tile_ids.push(id as u32);
                out.tile_masks.push(mask);
            }
            debug_assert_eq!(out.stamps.len() - start, mask.count_ones() as usize);
        }
        self.uavs
            .for_each_changed_where(since, t, keep, |s| out.uav_sightings.push(s));
        self.targets
            .for_each_changed_where(since, t, keep, |s| out.target_sightings.push(s));
    }

    /// Checks that a delta fits these maps at step `now` (see [`check_delta`]).
    pub fn check(&self, d: &MapDelta, now: u32) -> Result<(), DeltaError> {
        check_delta(d, self.layout, self.uavs.ids(), self.targets.ids(), now)
    }

    /// Merges a peer's delta at step `t` (element-wise max). The delta is checked first and
    /// refused whole if it does not fit.
    pub fn merge(&mut self, d: &MapDelta, t: u32) -> Result<(), DeltaError> {
        self.check(d, t)?;
        self.merge_trusted(d, t);
        Ok(())
    }

    /// [`Self::merge`] for a delta already checked against this mission (the relay's output).
    pub fn merge_trusted(&mut self, d: &MapDelta, t: u32) {
        let w = self.cells.grid().width as usize;
        let v = merge_version(t);
        let side = TILE as usize;
        for (id, mask, stamps) in d.tiles() {
            let (x0, y0, nx, ny) = self.layout.extent(id);
            let (x0, y0, nx, ny) = (x0 as usize, y0 as usize, nx as usize, ny as usize);
            let mut changed = false;
            if mask == ALL_CELLS {
                for dx in 0..nx {
                    let src = &stamps[dx * side..dx * side + ny];
                    changed |= self.cells.raise_run((x0 + dx) * w + y0, src);
                }
            } else {
                let mut next = stamps.iter();
                for_each_cell(mask, |c| {
                    let s = *next.next().expect("one stamp per selected cell");
                    let (dx, dy) = (c / side, c % side);
                    // Cells of a padded edge tile beyond the grid change nothing.
                    if dx < nx && dy < ny {
                        changed |= self.cells.raise_cell((x0 + dx) * w + y0 + dy, s);
                    }
                });
            }
            if changed {
                self.tile_version[id] = v;
            }
        }
        for &s in &d.uav_sightings {
            self.uavs.record(s, v);
        }
        for &s in &d.target_sightings {
            self.targets.record(s, v);
        }
    }

    /// An empty [`PreMerge`] shaped for these maps.
    pub fn pre_merge(&self) -> PreMerge {
        PreMerge {
            tile_version: vec![0; self.tile_version.len()],
            stamps: vec![0; self.cells.seen.len()],
            uavs: SightingTable::new(self.uavs.ids(), self.uavs.window()),
            targets: SightingTable::new(self.targets.ids(), self.targets.window()),
        }
    }

    /// Merges at step `t` a peer's maps at the same step as they stood before this step's
    /// merges (`peer`, with the tiles and rows its merges changed read from `peer_saved`):
    /// their tiles and sighting rows changed after version `since`, by element-wise max. A
    /// tile or row of these maps, before the step's first change to it, is copied into
    /// `saved`, so that peers merging from these maps later in the step read them as they
    /// stood before. The in-process exchange of docs/model.md §3.5: it equals the full-map
    /// merge, as the relay's deliveries do.
    pub fn merge_peer(
        &mut self,
        saved: &mut PreMerge,
        peer: &Knowledge,
        peer_saved: &PreMerge,
        since: u32,
        t: u32,
    ) {
        let v = merge_version(t);
        for (id, &live) in peer.tile_version.iter().enumerate() {
            let (version, src) = if live == v {
                (peer_saved.tile_version[id], &peer_saved.stamps)
            } else {
                (live, &peer.cells.seen)
            };
            if version <= since {
                continue;
            }
            let tile = TileRows::of(self.layout, id);
            // The step's first change to the tile saves it as it stood; a copy made for a
            // tile that then does not change is never read (its version is not `v`).
            let first = self.tile_version[id] != v;
            if !self
                .cells
                .raise_rows(src, tile, first.then_some(&mut saved.stamps[..]))
            {
                continue;
            }
            if first {
                saved.tile_version[id] = self.tile_version[id];
            }
            self.tile_version[id] = v;
        }
        let (uavs, saved_uavs) = (&mut self.uavs, &mut saved.uavs);
        peer.uavs
            .for_each_changed_before(&peer_saved.uavs, v, since, t, |s| {
                uavs.record_saving(s, v, saved_uavs);
            });
        let (targets, saved_targets) = (&mut self.targets, &mut saved.targets);
        peer.targets
            .for_each_changed_before(&peer_saved.targets, v, since, t, |s| {
                targets.record_saving(s, v, saved_targets);
            });
    }

    /// MU value at `cell` and step `t` as seen by UAV `own` (its own trail excluded).
    pub fn uav_value(&self, own: u16, cell: Cell, t: u32, decay: u32) -> f32 {
        self.uavs
            .live(t)
            .filter(|s| s.id != own && s.cell == cell)
            .map(|s| decayed(t, s.step, decay))
            .fold(0.0, f32::max)
    }

    /// MT value at `cell` and step `t`.
    pub fn target_value(&self, cell: Cell, t: u32, decay: u32) -> f32 {
        self.targets
            .live(t)
            .filter(|s| s.cell == cell)
            .map(|s| decayed(t, s.step, decay))
            .fold(0.0, f32::max)
    }

    /// `min(sum over cells of the MT value, 1)` at step `t` (h_r1, eq. 30). Allocation-free:
    /// sightings come newest first, so a cell counts once, through the first one met.
    pub fn target_value_sum_clipped(&self, t: u32, decay: u32) -> f64 {
        let mut sum = 0.0;
        for (i, s) in self.targets.live(t).enumerate() {
            let v = decayed(t, s.step, decay);
            if v == 0.0 {
                break;
            }
            if !self.targets.live(t).take(i).any(|o| o.cell == s.cell) {
                sum += f64::from(v);
                if sum >= 1.0 {
                    return 1.0;
                }
            }
        }
        sum
    }

    /// Writes the 4-channel crop centred on `centre` (docs/model.md §4) into `out`
    /// (`4 * crop * crop` floats, NCHW for one sample). With a reach beyond the crop's half
    /// side, the outer pixels cover blocks of cells ([`ObsParams::reach`]).
    pub fn write_observation(&self, own: u16, centre: Cell, t: u32, p: ObsParams, out: &mut [f32]) {
        let c = p.crop as i32;
        let plane = (c * c) as usize;
        assert_eq!(
            out.len(),
            4 * plane,
            "observation buffer must hold 4 x crop x crop"
        );
        if !crate::compact::has_compact_form(p) {
            self.write_foveal_observation(own, centre, t, p, out);
            return;
        }
        // The compact sample on the stack up to the paper's crop.
        const ON_STACK: usize = crate::compact::compact_len(21);
        let n = crate::compact::compact_len(p.crop);
        let (mut stack, mut heap) = ([0u16; ON_STACK], Vec::new());
        let sample = if n <= ON_STACK {
            &mut stack[..n]
        } else {
            heap.resize(n, 0);
            &mut heap[..]
        };
        crate::compact::write_compact(self, own, centre, t, p, sample);
        crate::compact::expand(sample, out);
    }
}

impl Knowledge {
    /// [`Knowledge::write_observation`] for a reach beyond the crop's half side: each pixel
    /// holds its block of cells ([`Fovea`]): plane 1 the share of the block off the grid
    /// (the own-position mark at the centre), plane 2 the mean of the cells' recency
    /// fractions (1 off the grid), planes 3 and 4 the largest decayed value in the block.
    /// With single-cell blocks this is exactly the uniform crop.
    fn write_foveal_observation(
        &self,
        own: u16,
        centre: Cell,
        t: u32,
        p: ObsParams,
        out: &mut [f32],
    ) {
        let fovea = Fovea::new(p.crop, p.reach);
        let c = p.crop as usize;
        let plane = c * c;
        let (o1, rest) = out.split_at_mut(plane);
        let (o2, rest) = rest.split_at_mut(plane);
        let (o3, o4) = rest.split_at_mut(plane);
        o1.fill(0.0);
        o2.fill(0.0);
        o3.fill(0.0);
        o4.fill(0.0);
        let grid = self.cells.grid();
        let raw = self.cells.raw();
        let inv_t = if t == 0 { 0.0 } else { 1.0 / t as f32 };
        let reach = p.reach as i32;
        for dx in -reach..=reach {
            let row = fovea.pixel(dx) * c;
            let x = centre.x + dx;
            let on_row = x >= 0 && x < grid.length;
            for dy in -reach..=reach {
                let i = row + fovea.pixel(dy);
                let y = centre.y + dy;
                if on_row && y >= 0 && y < grid.width {
                    let r = raw[x as usize * grid.width as usize + y as usize];
                    o2[i] += f32::from(r.saturating_sub(1)) * inv_t;
                } else {
                    o1[i] += 1.0;
                    o2[i] += 1.0;
                }
            }
        }
        for (k, (a, b)) in o1.iter_mut().zip(o2.iter_mut()).enumerate() {
            let n = fovea.cells(k / c) * fovea.cells(k % c);
            *a /= n as f32;
            *b /= n as f32;
        }
        o1[c / 2 * c + c / 2] = 1.0;
        let index = |cell: Cell| {
            let (dx, dy) = (cell.x - centre.x, cell.y - centre.y);
            (dx.abs() <= reach && dy.abs() <= reach).then(|| fovea.pixel(dx) * c + fovea.pixel(dy))
        };
        self.uavs.for_each_younger(t, p.uav_decay, |s| {
            if s.id != own {
                if let Some(i) = index(s.cell) {
                    o3[i] = o3[i].max(decayed(t, s.step, p.uav_decay));
                }
            }
        });
        self.targets.for_each_younger(t, p.target_decay, |s| {
            if let Some(i) = index(s.cell) {
                o4[i] = o4[i].max(decayed(t, s.step, p.target_decay));
            }
        });
    }
}

/// Which pixel of a crop row (or column) covers each cell offset, for a crop of side `crop`
/// reaching `reach` cells from its centre: the inner `half / 2` pixels on each side of the
/// centre are one cell each; the outer `m = half - half / 2` split the `n = reach - half / 2`
/// further offsets into blocks, outer block `j` covering distances
/// `half / 2 + floor(j n / m) + 1 ..= half / 2 + floor((j + 1) n / m)`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Fovea {
    reach: i32,
    /// Pixel index for each offset `-reach..=reach`.
    pixel: Vec<usize>,
    /// Cells covered by each pixel index.
    cells: Vec<usize>,
}

impl Fovea {
    /// The layout of a crop of side `crop` (odd) reaching `reach` cells (at least `crop / 2`).
    pub fn new(crop: u32, reach: u32) -> Self {
        let half = (crop / 2) as usize;
        let reach = reach.max(crop / 2) as usize;
        let inner = half / 2;
        let (m, n) = (half - inner, reach - inner);
        // The ring (pixel distance from the centre) of each offset distance 0..=reach.
        let mut ring: Vec<usize> = (0..=inner).collect();
        for j in 0..m {
            let (lo, hi) = (inner + j * n / m + 1, inner + (j + 1) * n / m);
            ring.extend((lo..=hi).map(|_| inner + 1 + j));
        }
        let pixel: Vec<usize> = (0..=2 * reach)
            .map(|i| match i.cmp(&reach) {
                std::cmp::Ordering::Less => half - ring[reach - i],
                _ => half + ring[i - reach],
            })
            .collect();
        let mut cells = vec![0; 2 * half + 1];
        for &p in &pixel {
            cells[p] += 1;
        }
        Self {
            reach: reach as i32,
            pixel,
            cells,
        }
    }

    /// The pixel index covering offset `d` (`|d| <= reach`).
    pub fn pixel(&self, d: i32) -> usize {
        self.pixel[(d + self.reach) as usize]
    }

    /// How many cell offsets pixel index `p` covers.
    pub fn cells(&self, p: usize) -> usize {
        self.cells[p]
    }
}

/// What the observation crop needs besides the maps.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ObsParams {
    /// C_input.
    pub crop: u32,
    /// t_U.
    pub uav_decay: u32,
    /// t_T.
    pub target_decay: u32,
    /// How many cells the crop reaches from its centre: `crop / 2` is the paper's crop, one
    /// cell per pixel; beyond, the outer pixels cover blocks of cells ([`Fovea`]).
    pub reach: u32,
}

impl ObsParams {
    /// The crop parameters of a mission.
    pub fn of(cfg: &crate::config::MissionConfig) -> Self {
        Self {
            crop: cfg.crop,
            uav_decay: cfg.uav_decay,
            target_decay: cfg.target_decay,
            reach: cfg.view_reach(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::FovShape;

    /// The sum of `step + 1 - 1` over the grid, by its definition.
    fn step_sum_of(g: &StampGrid) -> u64 {
        g.seen.iter().map(|&s| u64::from(s.saturating_sub(1))).sum()
    }

    proptest::proptest! {
        /// `stamp_run` and `raise_tile_rows` equal their scalar definitions, on runs at the
        /// end of the buffer too, and the step sum they maintain is the grid's.
        #[test]
        fn the_stamp_kernels_equal_their_definitions(
            cells in proptest::collection::vec(0u16..6, 8 * 24),
            other in proptest::collection::vec(0u16..6, 8 * 24),
            start in 0usize..8 * 24,
            len in 0usize..20,
            v in 6u16..9,
            rows in 1usize..8,
            extreme in proptest::prelude::any::<bool>(),
        ) {
            let lift = |s: u16| if extreme && s == 5 { u16::MAX - 1 } else { s };
            let cells: Vec<u16> = cells.into_iter().map(lift).collect();
            let other: Vec<u16> = other.into_iter().map(lift).collect();
            let v = if extreme { u16::MAX } else { v };
            let len = len.min(cells.len() - start);
            let mut fast = cells.clone();
            let old = stamp_run(&mut fast, start, len, v);
            let mut slow = cells.clone();
            slow[start..start + len].fill(v);
            let want: u64 = cells[start..start + len]
                .iter()
                .map(|&s| u64::from(s.saturating_sub(1)))
                .sum();
            proptest::prop_assert_eq!(fast, slow);
            proptest::prop_assert_eq!(old, want);

            let grid = Grid { length: 8, width: 24 };
            let mut g = StampGrid::new(grid);
            g.seen.clone_from(&cells);
            g.step_sum = step_sum_of(&g);
            // Full tile rows from (x0, y0): `rows` rows of 8, 24 cells apart.
            let first = (8 - rows) * 24 + start % 17;
            let tile = TileRows { start: first, stride: 24, rows, len: TILE_SIDE };
            let mut saved = vec![7u16; cells.len()];
            let keep = extreme;
            let changed = g.raise_rows(&other, tile, keep.then_some(&mut saved[..]));
            let mut want = cells.clone();
            let mut want_saved = vec![7u16; cells.len()];
            for row in (0..rows).map(|i| first + i * 24) {
                for i in row..row + TILE_SIDE {
                    want[i] = want[i].max(other[i]);
                    if keep {
                        want_saved[i] = cells[i];
                    }
                }
            }
            proptest::prop_assert_eq!(changed, want != cells);
            proptest::prop_assert_eq!(&g.seen, &want);
            proptest::prop_assert_eq!(&saved, &want_saved);
            proptest::prop_assert_eq!(g.step_sum, step_sum_of(&g));
        }
    }

    proptest::proptest! {
        /// `StampGrid::observe` (its runs batched into 16-lane windows, 16- or 32-bit sums,
        /// single runs past the batch's reach, FOVs wholly on the grid without clipping)
        /// stamps exactly the FOV's cells, reports its runs, and keeps the step sum the
        /// grid's, near the grid's edges and with t large; `observe_both` stamps two grids as
        /// two calls would.
        #[test]
        fn observing_a_fov_stamps_its_cells_and_keeps_the_sum(
            (length, width) in (1i32..30, 1i32..30),
            stamps in proptest::collection::vec(0u16..50, 30 * 30),
            (x, y) in (-3i32..33, -3i32..33),
            range in 0.0f64..10.0,
            square in proptest::prelude::any::<bool>(),
            late in proptest::prelude::any::<bool>(),
        ) {
            let grid = Grid { length, width };
            let shape = if square { FovShape::Square } else { FovShape::Disc };
            let footprint = Footprint::new(shape, range);
            // A late t sums in 32 bits; every stored stamp stays at most t + 1.
            let t = if late { 60_000 } else { 49 };
            let lift = |s: u16| if late { s * 1_200 } else { s };
            let mut g = StampGrid::new(grid);
            g.seen = stamps[..grid.cells()].iter().map(|&s| lift(s)).collect();
            g.step_sum = step_sum_of(&g);
            let centre = Cell::new(x, y);
            let mut want = g.seen.clone();
            for cx in 0..length {
                for cy in 0..width {
                    if footprint.covers(centre, Cell::new(cx, cy)) {
                        want[(cx * width + cy) as usize] = (t + 1) as u16;
                    }
                }
            }
            // Both at once: a second grid (the stamps reversed) beside this one, as each
            // would be alone.
            let (mut a, mut b) = (g.clone(), StampGrid::new(grid));
            b.seen = g.seen.iter().rev().copied().collect();
            b.step_sum = step_sum_of(&b);
            let mut b_alone = b.clone();
            let mut reported = Vec::new();
            g.observe(&footprint, centre, t, |x, lo, hi| reported.push((x, lo, hi)));
            proptest::prop_assert_eq!(&g.seen, &want);
            proptest::prop_assert_eq!(g.step_sum, step_sum_of(&g));
            let runs: Vec<_> = footprint.runs(grid, centre).collect();
            proptest::prop_assert_eq!(&reported, &runs);
            let mut reported_both = Vec::new();
            a.observe_both(&mut b, &footprint, centre, t, |x, lo, hi| {
                reported_both.push((x, lo, hi))
            });
            b_alone.observe(&footprint, centre, t, |_, _, _| {});
            proptest::prop_assert_eq!(&a, &g);
            proptest::prop_assert_eq!(&b, &b_alone);
            proptest::prop_assert_eq!(b.step_sum, step_sum_of(&b));
            proptest::prop_assert_eq!(reported_both, runs);
        }
    }

    #[test]
    fn the_fov_masks_are_the_cells_a_scan_finds() {
        let mut checked = 0;
        for (length, width) in [(50, 50), (13, 19), (1, 1), (8, 64), (100, 7)] {
            let grid = Grid { length, width };
            for shape in [FovShape::Disc, FovShape::Square] {
                for range in [0.0, 1.0, 3.5, 5.0, 12.0] {
                    let fp = Footprint::new(shape, range);
                    for i in (0..grid.cells()).step_by(7) {
                        let centre = grid.cell(i);
                        let t = 9;
                        let mut k = Knowledge::new(grid, 1, 1, 11);
                        k.observe_fov(&fp, centre, t);
                        let mut scan = MapDelta::default();
                        k.sensed_since(0, sense_version(t - 1), t, &mut scan);
                        let mut fast = MapDelta::default();
                        assert!(k.fov_masks(&fp, centre, t, &mut fast));
                        assert_eq!(fast.tile_ids, scan.tile_ids, "{grid:?} {centre:?} {range}");
                        assert_eq!(fast.tile_masks, scan.tile_masks);
                        assert_eq!(fast.stamps, scan.stamps);
                        checked += 1;
                    }
                }
            }
        }
        assert!(checked > 1000, "{checked}");
    }
}
