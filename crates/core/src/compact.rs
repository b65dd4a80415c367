//! The observation o_t in integers (docs/model.md §4.1): what the crop reads off the maps,
//! before it becomes floats. A compact sample is `compact_len(crop)` `u16`s: a header (t,
//! the decay periods, the crop's rows and columns on the grid, how the sightings are held),
//! the cells' raw stamps, and the UAV and target sightings as decay levels (`period - age`):
//! a list of (pixel, level) pairs, or, when the list would not fit, two dense planes.
//! [`expand`] turns it into the float crop, which [`Knowledge::write_observation`] is made
//! of, so a network's first layer can read compact samples: at most 2.6 KB per agent-step
//! to keep at the paper's crop instead of 7 KB, and about 1 KB to write at the defaults.

use crate::geometry::Cell;
use crate::maps::{Knowledge, ObsParams};

/// `u16`s before the planes: t (low, high), t_U, t_T, the crop's rows and columns on the
/// grid as half-open ranges (row start, row end, column start, column end), then the number
/// of UAV and of target pairs in the sightings list, or [`DENSE`] twice for dense planes.
pub const HEADER: usize = 10;

/// The header's pair counts when the sightings are held as two dense planes.
pub const DENSE: u16 = u16::MAX;

/// `u16`s in one compact sample of side `crop`.
pub const fn compact_len(crop: u32) -> usize {
    HEADER + 3 * (crop * crop) as usize
}

/// Whether the crop of `p` has a compact form: the paper's crop, one cell per pixel (a
/// foveal crop's pixels average blocks of cells).
pub fn has_compact_form(p: ObsParams) -> bool {
    p.reach == p.crop / 2
        && p.uav_decay <= u32::from(u16::MAX)
        && p.target_decay <= u32::from(u16::MAX)
}

/// Writes the compact form of the crop centred on `centre` into `out` (`compact_len(crop)`).
/// Off the grid the stamps are 0; past the sightings list the values are left as they were.
///
/// # Panics
/// If the crop has no compact form ([`has_compact_form`]) or `out` has the wrong length.
pub fn write_compact(
    knowledge: &Knowledge,
    own: u16,
    centre: Cell,
    t: u32,
    p: ObsParams,
    out: &mut [u16],
) {
    assert!(has_compact_form(p), "a foveal crop has no compact form");
    let c = p.crop as i32;
    let plane = (c * c) as usize;
    assert_eq!(
        out.len(),
        compact_len(p.crop),
        "compact buffer must hold the header and 3 planes"
    );
    let (header, planes) = out.split_at_mut(HEADER);
    let (stamps, sightings) = planes.split_at_mut(plane);
    let grid = knowledge.cells().grid();
    let half = c / 2;
    let (x0, y0) = (centre.x - half, centre.y - half);
    let rows = ((-x0).clamp(0, c), (grid.length - x0).clamp(0, c));
    let cols = ((-y0).clamp(0, c), (grid.width - y0).clamp(0, c));
    let raw = knowledge.cells().raw();
    let width = grid.width as usize;
    let (lo, hi) = (cols.0 as usize, cols.1 as usize);
    // Every on-grid stamp is written below; only a crop that leaves the grid has cells to zero.
    if rows != (0, c) || cols != (0, c) {
        stamps.fill(0);
    }
    if lo < hi {
        let (side, n) = (c as usize, hi - lo);
        let mut src = (x0 + rows.0) as usize * width + (y0 + lo as i32) as usize;
        for row in stamps[rows.0 as usize * side..rows.1 as usize * side].chunks_exact_mut(side) {
            let (from, to) = (&raw[src..src + n], &mut row[lo..hi]);
            // The paper's crop on the grid: a fixed-size move the compiler unrolls.
            if let (Ok(to), Ok(from)) = (
                <&mut [u16; 21]>::try_from(&mut *to),
                <&[u16; 21]>::try_from(from),
            ) {
                *to = *from;
            } else {
                copy_lanes(from, to);
            }
            src += width;
        }
    }
    // The list first: (pixel, level) pairs, UAVs then targets, as long as they fit.
    let capacity = if plane <= usize::from(DENSE) {
        sightings.len() / 2
    } else {
        0
    };
    let mut list = PairList {
        out: sightings,
        capacity,
        len: 0,
    };
    let mut uav_pairs = 0;
    let crop = (x0, y0, c);
    sightings_in_crop(knowledge, own, t, p, crop, |uav, i, v| {
        list.push(i, v);
        if uav {
            uav_pairs = list.len;
        }
    });
    let (pairs, sightings) = (list.len, list.out);
    let head = [
        t as u16,
        (t >> 16) as u16,
        p.uav_decay as u16,
        p.target_decay as u16,
        rows.0 as u16,
        rows.1 as u16,
        cols.0 as u16,
        cols.1 as u16,
    ];
    header[..8].copy_from_slice(&head);
    if pairs <= capacity {
        header[8] = uav_pairs as u16;
        header[9] = (pairs - uav_pairs) as u16;
        return;
    }
    // Too many to list: the youngest level at each pixel, in two planes.
    header[8] = DENSE;
    header[9] = DENSE;
    let (uavs, targets) = sightings.split_at_mut(plane);
    uavs.fill(0);
    targets.fill(0);
    sightings_in_crop(knowledge, own, t, p, crop, |uav, i, v| {
        let levels = if uav { &mut *uavs } else { &mut *targets };
        levels[i] = levels[i].max(v);
    });
}

/// Calls `emit(is a UAV, pixel, level)` for each live sighting in the crop whose top-left cell
/// is `(x0, y0)` and side `c`: the other UAVs' (not `own`), then the targets'.
#[inline(always)]
fn sightings_in_crop(
    knowledge: &Knowledge,
    own: u16,
    t: u32,
    p: ObsParams,
    (x0, y0, c): (i32, i32, i32),
    mut emit: impl FnMut(bool, usize, u16),
) {
    let index = |cell: Cell| {
        let (k, l) = (cell.x - x0, cell.y - y0);
        (k >= 0 && l >= 0 && k < c && l < c).then_some((k * c + l) as usize)
    };
    let level = |step: u32, period: u32| (period - t.saturating_sub(step)) as u16;
    knowledge.uavs().for_each_younger(t, p.uav_decay, |s| {
        if let Some(i) = index(s.cell).filter(|_| s.id != own) {
            emit(true, i, level(s.step, p.uav_decay));
        }
    });
    knowledge
        .targets()
        .for_each_younger(t, p.target_decay, |s| {
            if let Some(i) = index(s.cell) {
                emit(false, i, level(s.step, p.target_decay));
            }
        });
}

/// The sightings list as it is written: pairs past `capacity` are counted, not stored.
struct PairList<'a> {
    out: &'a mut [u16],
    capacity: usize,
    len: usize,
}

impl PairList<'_> {
    #[inline(always)]
    fn push(&mut self, pixel: usize, level: u16) {
        if self.len < self.capacity {
            self.out[2 * self.len] = pixel as u16;
            self.out[2 * self.len + 1] = level;
        }
        self.len += 1;
    }
}

/// `out.copy_from_slice(src)` for a crop row (equal lengths): a row of 8 to 24 values is
/// three 8-lane moves that overlap as needed (a row is too short for a call to `memcpy` to
/// pay, and a loop of moves compiles to one).
#[inline(always)]
fn copy_lanes(src: &[u16], out: &mut [u16]) {
    let n = src.len();
    if !(8..=24).contains(&n) {
        out.copy_from_slice(src);
        return;
    }
    // [0, 8), [min(8, n - 8), +8) and [n - 8, n) cover [0, n) for 8 <= n <= 24.
    for at in [0, (n - 8).min(8), n - 8] {
        let s: &[u16; 8] = src[at..at + 8].try_into().expect("8 lanes");
        let o: &mut [u16; 8] = (&mut out[at..at + 8]).try_into().expect("8 lanes");
        *o = *s;
    }
}

/// The header fields of a compact sample.
#[derive(Clone, Copy, Debug)]
struct Header {
    inv_t: f32,
    uav_period: f32,
    target_period: f32,
    rows: (usize, usize),
    cols: (usize, usize),
    /// UAV and target pairs in the sightings list; `None` for dense planes.
    pairs: Option<(usize, usize)>,
}

impl Header {
    fn of(sample: &[u16]) -> Self {
        let t = u32::from(sample[0]) | u32::from(sample[1]) << 16;
        Self {
            inv_t: if t == 0 { 0.0 } else { 1.0 / t as f32 },
            uav_period: f32::from(sample[2]),
            target_period: f32::from(sample[3]),
            rows: (usize::from(sample[4]), usize::from(sample[5])),
            cols: (usize::from(sample[6]), usize::from(sample[7])),
            pairs: (sample[8] != DENSE).then(|| (usize::from(sample[8]), usize::from(sample[9]))),
        }
    }
}

/// Writes the float crop (`4 * crop * crop`, NCHW, docs/model.md §4) of the compact sample
/// `sample` into `out`, the side taken from `out`: exactly what
/// [`Knowledge::write_observation`] writes for the same maps. Compiled for each SIMD
/// instruction set and picked at run time; every lane computes what the scalar code would.
///
/// # Panics
/// If `out` does not hold four square planes, `sample` is not a compact sample of their
/// side, or its header's column range or a listed pixel reaches beyond that side (a sample
/// [`write_compact`] did not write).
#[multiversion::multiversion(targets = "simd")]
pub fn expand(sample: &[u16], out: &mut [f32]) {
    let plane = out.len() / 4;
    let crop = plane.isqrt();
    assert!(
        4 * crop * crop == out.len() && crop % 2 == 1,
        "observation buffer must hold 4 x crop x crop (crop odd)"
    );
    assert_eq!(
        sample.len(),
        HEADER + 3 * plane,
        "compact sample of side {crop}"
    );
    let h = Header::of(sample);
    let (stamps, sightings) = sample[HEADER..].split_at(plane);
    let (o1, rest) = out.split_at_mut(plane);
    let (o2, rest) = rest.split_at_mut(plane);
    let (o3, o4) = rest.split_at_mut(plane);
    o1.fill(0.0);
    let (lo, hi) = h.cols;
    for (k, ((r1, r2), src)) in o1
        .chunks_exact_mut(crop)
        .zip(o2.chunks_exact_mut(crop))
        .zip(stamps.chunks_exact(crop))
        .enumerate()
    {
        if k < h.rows.0 || k >= h.rows.1 || lo >= hi {
            r1.fill(1.0);
            r2.fill(1.0);
            continue;
        }
        r1[..lo].fill(1.0);
        r2[..lo].fill(1.0);
        r1[hi..].fill(1.0);
        r2[hi..].fill(1.0);
        stamps_to_fractions(&src[lo..hi], h.inv_t, &mut r2[lo..hi]);
    }
    o1[crop / 2 * crop + crop / 2] = 1.0;
    let Some((uav_pairs, target_pairs)) = h.pairs else {
        let (uavs, targets) = sightings.split_at(plane);
        levels_to_values(uavs, h.uav_period, o3);
        levels_to_values(targets, h.target_period, o4);
        return;
    };
    // Division is monotone, so the largest value at a pixel is its largest level's (as dense).
    let (uavs, targets) = sightings[..2 * (uav_pairs + target_pairs)].split_at(2 * uav_pairs);
    for (pairs, period, o) in [(uavs, h.uav_period, o3), (targets, h.target_period, o4)] {
        o.fill(0.0);
        for pair in pairs.chunks_exact(2) {
            let v = &mut o[usize::from(pair[0])];
            *v = v.max(f32::from(pair[1]) / period);
        }
    }
}

/// `out[i] = (raw[i] - 1) / t` (0 for never-observed cells), eight lanes at a time.
#[inline(always)]
fn stamps_to_fractions(raw: &[u16], inv_t: f32, out: &mut [f32]) {
    lanes_of(raw, out, |r| f32::from(r.saturating_sub(1)) * inv_t);
}

/// `out[i] = level[i] / period`, the decayed value of eqs. 14-15 and 18-19.
#[inline(always)]
fn levels_to_values(levels: &[u16], period: f32, out: &mut [f32]) {
    lanes_of(levels, out, |v| f32::from(v) / period);
}

/// `out[i] = f(src[i])`, eight lanes at a time, the last eight again (overlapping) instead of
/// a scalar tail.
#[inline(always)]
fn lanes_of(src: &[u16], out: &mut [f32], f: impl Fn(u16) -> f32) {
    let n = src.len();
    if n < 8 {
        for (o, &r) in out.iter_mut().zip(src) {
            *o = f(r);
        }
        return;
    }
    let lanes = |r: &[u16], o: &mut [f32]| {
        let r: &[u16; 8] = r.try_into().expect("8 lanes");
        let o: &mut [f32; 8] = o.try_into().expect("8 lanes");
        for i in 0..8 {
            o[i] = f(r[i]);
        }
    };
    for (o, r) in out.chunks_exact_mut(8).zip(src.chunks_exact(8)) {
        lanes(r, o);
    }
    lanes(&src[n - 8..], &mut out[n - 8..n]);
}
