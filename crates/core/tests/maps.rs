//! Properties of the maps: merging is a semilattice join, decayed values equal the paper's
//! float recursion, crops equal a dense reference.

use argus_core::geometry::{Cell, Footprint, Grid};
use argus_core::maps::{
    decayed, newer_cells, raise_stamps, CellMask, Fovea, Knowledge, MapDelta, ObsParams, TILE_CELLS,
};
use argus_core::FovShape;
use proptest::prelude::*;

const GRID: Grid = Grid {
    length: 19,
    width: 13,
};
const UAVS: usize = 4;
const TARGETS: usize = 5;
const WINDOW: u32 = 11;

/// A random history: FOV observations, UAV and target sightings, at steps up to `t`.
#[derive(Clone, Debug)]
struct History {
    events: Vec<(u8, u16, i32, i32, u32)>,
}

fn history(t: u32) -> impl Strategy<Value = History> {
    prop::collection::vec(
        (0u8..3, 0u16..5, 0..GRID.length, 0..GRID.width, 0..=t),
        0..25,
    )
    .prop_map(|events| History { events })
}

fn build(h: &History) -> Knowledge {
    let fp = Footprint::new(FovShape::Disc, 3.0);
    let mut k = Knowledge::new(GRID, UAVS, TARGETS, WINDOW);
    let mut events = h.events.clone();
    // Sensing happens in step order.
    events.sort_by_key(|e| e.4);
    for (kind, id, x, y, step) in events {
        let c = Cell::new(x, y);
        match kind {
            0 => k.observe_fov(&fp, c, step),
            1 => k.record_uav(id % UAVS as u16, c, step),
            _ => k.record_target(id % TARGETS as u16, c, step),
        }
    }
    k
}

const T: u32 = 30;

fn full(k: &Knowledge, from: u16) -> MapDelta {
    let mut d = MapDelta::default();
    k.delta_since(from, 0, T, &mut d);
    d
}

/// What every reader sees: raw MC, MU values per reader, MT values.
fn readings(k: &Knowledge) -> (Vec<u16>, Vec<f32>) {
    let mut values = Vec::new();
    for i in 0..GRID.cells() {
        let c = GRID.cell(i);
        for own in 0..UAVS as u16 {
            values.push(k.uav_value(own, c, T, 5));
        }
        values.push(k.target_value(c, T, 8));
    }
    (k.cells().raw().to_vec(), values)
}

fn merged(a: &Knowledge, b: &Knowledge) -> Knowledge {
    let mut m = a.clone();
    m.merge(&full(b, 1), T).unwrap();
    m
}

proptest! {
    #[test]
    fn merge_is_commutative(a in history(T), b in history(T)) {
        let (a, b) = (build(&a), build(&b));
        prop_assert_eq!(readings(&merged(&a, &b)), readings(&merged(&b, &a)));
    }

    #[test]
    fn merge_is_associative(a in history(T), b in history(T), c in history(T)) {
        let (a, b, c) = (build(&a), build(&b), build(&c));
        let left = merged(&merged(&a, &b), &c);
        let right = merged(&a, &merged(&b, &c));
        prop_assert_eq!(readings(&left), readings(&right));
    }

    #[test]
    fn merge_is_idempotent(a in history(T), b in history(T)) {
        let (a, b) = (build(&a), build(&b));
        let once = merged(&a, &b);
        prop_assert_eq!(readings(&merged(&once, &b)), readings(&once));
        prop_assert_eq!(readings(&merged(&a, &a)), readings(&a));
    }

    #[test]
    fn delta_since_a_version_carries_every_later_change(a in history(T), b in history(T)) {
        // A peer that already holds `a` and gets only the tiles changed after `a`'s version
        // ends up with the same MC as one that gets every tile.
        let base = build(&a);
        let mut grown = base.clone();
        let v = base.version();
        grown.merge(&full(&build(&b), 2), T).unwrap();
        let mut d = MapDelta::default();
        grown.delta_since(0, v, T, &mut d);
        let mut partial = base.clone();
        partial.merge(&d, T).unwrap();
        let mut whole = base.clone();
        whole.merge(&full(&grown, 0), T).unwrap();
        prop_assert_eq!(partial.cells().raw(), whole.cells().raw());
    }

    #[test]
    fn decay_equals_the_float_recursion(period in 1u32..40, age in 0u32..60) {
        // Eqs. 15/19: the value starts at 1 and loses 1/period each step, floored at 0.
        let mut v = 1.0f64;
        for _ in 0..age {
            v = (v - 1.0 / f64::from(period)).max(0.0);
        }
        let exact = f64::from(decayed(100 + age, 100, period));
        prop_assert!((exact - v).abs() < 1e-6, "exact {} recursion {}", exact, v);
    }

    #[test]
    fn crop_equals_a_dense_reference(a in history(T), x in -3..GRID.length + 3, y in -3..GRID.width + 3, own in 0u16..UAVS as u16) {
        let k = build(&a);
        let p = ObsParams { crop: 21, uav_decay: 5, target_decay: 8, reach: 10 };
        let centre = Cell::new(x.clamp(0, GRID.length - 1), y.clamp(0, GRID.width - 1));
        let mut fast = vec![f32::NAN; 4 * 21 * 21];
        k.write_observation(own, centre, T, p, &mut fast);
        for kk in 0..21 {
            for l in 0..21 {
                let c = Cell::new(centre.x + kk - 10, centre.y + l - 10);
                let inside = GRID.contains(c);
                let expect = if inside {
                    [
                        f32::from(c == centre),
                        k.cells().last_seen(c).map_or(0.0, |s| s as f32 / T as f32),
                        k.uav_value(own, c, T, 5),
                        k.target_value(c, T, 8),
                    ]
                } else {
                    [1.0, 1.0, 0.0, 0.0]
                };
                for (ch, e) in expect.iter().enumerate() {
                    let got = fast[ch * 441 + (kk * 21 + l) as usize];
                    prop_assert!((got - e).abs() < 1e-6, "ch {} at {:?}: {} vs {}", ch, c, got, e);
                }
            }
        }
    }
}

proptest! {
    #[test]
    fn a_fovea_covers_every_offset_once_in_order(half in 1u32..20, extra in 0u32..60) {
        let (crop, reach) = (2 * half + 1, half + extra);
        let f = Fovea::new(crop, reach);
        let r = reach as i32;
        prop_assert_eq!(f.pixel(0), half as usize);
        for d in 1..=r {
            // Symmetric, one pixel step at most per cell, never backwards.
            prop_assert_eq!(f.pixel(-d), 2 * half as usize - f.pixel(d));
            prop_assert!(f.pixel(d) == f.pixel(d - 1) || f.pixel(d) == f.pixel(d - 1) + 1);
        }
        prop_assert_eq!(f.pixel(r), 2 * half as usize);
        let total: usize = (0..crop as usize).map(|p| f.cells(p)).sum();
        prop_assert_eq!(total, 2 * reach as usize + 1);
        for p in 0..crop as usize {
            prop_assert!(f.cells(p) >= 1);
            // The inner pixels are one cell each.
            if (p as i32 - half as i32).unsigned_abs() <= half / 2 {
                prop_assert_eq!(f.cells(p), 1);
            }
        }
    }

    #[test]
    fn a_foveal_crop_equals_a_dense_reference(a in history(T), x in -3..GRID.length + 3, y in -3..GRID.width + 3, own in 0u16..UAVS as u16, reach in 11u32..30) {
        let k = build(&a);
        let p = ObsParams { crop: 21, uav_decay: 5, target_decay: 8, reach };
        let centre = Cell::new(x.clamp(0, GRID.length - 1), y.clamp(0, GRID.width - 1));
        let mut got = vec![f32::NAN; 4 * 21 * 21];
        k.write_observation(own, centre, T, p, &mut got);
        let f = Fovea::new(21, reach);
        let r = reach as i32;
        // Each pixel's block, cell by cell: off-grid share, mean recency (1 off the grid),
        // largest MU and MT values.
        let mut expect = vec![[0.0f32; 4]; 441];
        let mut count = vec![0u32; 441];
        for dx in -r..=r {
            for dy in -r..=r {
                let i = f.pixel(dx) * 21 + f.pixel(dy);
                let c = Cell::new(centre.x + dx, centre.y + dy);
                count[i] += 1;
                let e = &mut expect[i];
                if GRID.contains(c) {
                    e[1] += k.cells().last_seen(c).map_or(0.0, |s| s as f32 / T as f32);
                    e[2] = e[2].max(k.uav_value(own, c, T, 5));
                    e[3] = e[3].max(k.target_value(c, T, 8));
                } else {
                    e[0] += 1.0;
                    e[1] += 1.0;
                }
            }
        }
        for i in 0..441 {
            let n = count[i] as f32;
            let mut e = expect[i];
            e[0] = if i == 10 * 21 + 10 { 1.0 } else { e[0] / n };
            e[1] /= n;
            for (ch, want) in e.iter().enumerate() {
                let v = got[ch * 441 + i];
                prop_assert!((v - want).abs() < 1e-5, "ch {} pixel {}: {} vs {}", ch, i, v, want);
            }
        }
    }
}

#[test]
fn a_uav_never_sees_its_own_trail() {
    let mut k = Knowledge::new(GRID, UAVS, TARGETS, WINDOW);
    k.record_uav(2, Cell::new(3, 3), 4);
    assert_eq!(k.uav_value(2, Cell::new(3, 3), 4, 5), 0.0);
    assert_eq!(k.uav_value(1, Cell::new(3, 3), 4, 5), 1.0);
    assert!((k.uav_value(1, Cell::new(3, 3), 6, 5) - 0.6).abs() < 1e-6);
}

#[test]
fn hostile_deltas_are_refused_whole() {
    let mut k = Knowledge::new(GRID, UAVS, TARGETS, WINDOW);
    let before = k.clone();
    let mut d = MapDelta {
        step: 5,
        tile_ids: vec![0],
        tile_masks: vec![argus_core::maps::ALL_CELLS],
        stamps: vec![3; 10],
        ..MapDelta::default()
    };
    assert!(k.merge(&d, 5).is_err(), "short tile");
    d.stamps = vec![3; argus_core::maps::TILE_CELLS];
    d.tile_ids = vec![999];
    assert!(k.merge(&d, 5).is_err(), "tile id");
    d.tile_ids = vec![0];
    d.stamps[7] = 99;
    assert!(k.merge(&d, 5).is_err(), "stamp from the future");
    d.stamps[7] = 1;
    d.target_sightings.push(argus_core::Sighting {
        id: 77,
        step: 1,
        cell: Cell::new(0, 0),
    });
    assert!(k.merge(&d, 5).is_err(), "unknown target");
    d.target_sightings.clear();
    assert!(
        k.merge(&d, 4).is_err(),
        "a delta from a step the receiver has not reached"
    );
    assert_eq!(k, before, "nothing applied");
    k.merge(&d, 5).unwrap();
    assert_eq!(k.cells().last_seen(Cell::new(0, 0)), Some(2));
}

proptest! {
    /// The history term equals its definition, summed in the same order bit for bit: each
    /// distinct cell once, by its newest live sighting (newest step first, ids ascending),
    /// clipped at 1; with more than 64 distinct cells too.
    #[test]
    fn history_term_equals_the_newest_first_scan(
        sightings in prop::collection::vec((0u16..120, 0i32..40, 0i32..40, 0u32..=30), 0..400),
        decay in 1u32..40,
        crowded in any::<bool>(),
        faint in any::<bool>(),
    ) {
        // Faint: every sighting nearly decayed (t = 400, t_T = 401), so that more than 64
        // distinct cells add up to less than 1.
        let (t, decay, window) = if faint { (400, 401, 401) } else { (30, decay, 12) };
        let grid = Grid { length: 40, width: 40 };
        let mut k = Knowledge::new(grid, 1, 120, window);
        for &(id, x, y, step) in &sightings {
            // Crowded: few cells, many sightings of each; else spread out.
            let c = if crowded { Cell::new(x % 3, y % 3) } else { Cell::new(x, y) };
            k.record_target(id, c, if faint { step % 3 } else { step });
        }
        let live: Vec<_> = k.targets().live(t).collect();
        let mut want = 0.0f64;
        for (i, s) in live.iter().enumerate() {
            let v = decayed(t, s.step, decay);
            if v > 0.0 && !live[..i].iter().any(|o| o.cell == s.cell) && want < 1.0 {
                want += f64::from(v);
            }
        }
        prop_assert_eq!(k.target_value_sum_clipped(t, decay).to_bits(), want.min(1.0).to_bits());
    }
}

#[test]
fn history_term_counts_each_cell_once_by_its_newest_sighting() {
    let mut k = Knowledge::new(GRID, UAVS, TARGETS, WINDOW);
    // Two targets seen on one cell at steps 2 and 4, one elsewhere at step 0; t = 6, t_T = 8.
    k.record_target(0, Cell::new(1, 1), 2);
    k.record_target(1, Cell::new(1, 1), 4);
    k.record_target(2, Cell::new(5, 5), 0);
    let expect = (8.0 - 2.0) / 8.0 + (8.0 - 6.0) / 8.0;
    assert!((k.target_value_sum_clipped(6, 8) - expect).abs() < 1e-6);
    k.record_target(3, Cell::new(2, 2), 6);
    assert_eq!(k.target_value_sum_clipped(6, 8), 1.0);
}

#[test]
fn the_relay_refuses_foreign_and_future_deltas() {
    use argus_core::relay::Relay;
    let mut relay = Relay::new(GRID, UAVS, TARGETS, WINDOW);
    let mut k = Knowledge::new(GRID, UAVS, TARGETS, WINDOW);
    k.observe_fov(&Footprint::new(FovShape::Disc, 2.0), Cell::new(4, 4), 3);
    let mut d = MapDelta::default();
    k.delta_since(1, 0, 3, &mut d);
    assert!(
        relay.accept(&d, 2).is_err(),
        "step 3 is in the future at step 2"
    );
    let mut foreign = d.clone();
    foreign.from = UAVS as u16;
    assert!(relay.accept(&foreign, 3).is_err(), "unknown sender");
    relay.accept(&d, 3).unwrap();
    // Receiver 0 gets sender 1's tiles until it acknowledges them, then nothing new.
    let mut out = MapDelta::default();
    relay.start_receiver(0);
    relay.deliver(0, 1, &mut out);
    assert_eq!(out.tile_ids, d.tile_ids);
    relay.start_receiver(0);
    relay.deliver(0, 1, &mut out);
    assert_eq!(out.tile_ids, d.tile_ids, "not acknowledged: sent again");
    // Within one step, what an earlier delivery brings is not sent again by another sender.
    let mut twin = d.clone();
    twin.from = 2;
    relay.accept(&twin, 3).unwrap();
    relay.deliver(0, 2, &mut out);
    assert!(out.tile_ids.is_empty(), "sender 1 already brings them");
    relay.acknowledge(0);
    relay.start_receiver(0);
    relay.deliver(0, 1, &mut out);
    assert!(out.tile_ids.is_empty(), "already acknowledged");
    // A receiver that holds a tile already (its own mirror) is not sent it.
    let mut own = d.clone();
    own.from = 3;
    relay.accept(&own, 3).unwrap();
    relay.start_receiver(3);
    relay.deliver(3, 1, &mut out);
    assert!(
        out.tile_ids.is_empty(),
        "receiver 3 published the same tiles"
    );
    // A receiver that lost its maps gets everything again.
    relay.forget_receiver(0);
    relay.start_receiver(0);
    relay.deliver(0, 1, &mut out);
    assert_eq!(out.tile_ids, d.tile_ids, "forgotten: everything again");
}

proptest! {
    /// A UAV that walks, senses and merges a peer's maps every step publishes the same delta
    /// through the FOV's masks as through the scan of its tiles.
    #[test]
    fn the_published_delta_from_the_fov_equals_the_scan(
        length in 1..40i32,
        width in 1..40i32,
        square in any::<bool>(),
        range in 0.0..9.0f64,
        walk in prop::collection::vec((-1..=1i32, -1..=1i32, any::<bool>()), 1..30),
    ) {
        let grid = Grid { length, width };
        let shape = if square { FovShape::Square } else { FovShape::Disc };
        let fp = Footprint::new(shape, range);
        let (mut me, mut peer) = (Knowledge::new(grid, 2, 1, 11), Knowledge::new(grid, 2, 1, 11));
        let (mut at, mut other) = (Cell::new(0, 0), Cell::new(length - 1, width - 1));
        let (mut published, mut fast, mut scan, mut full) =
            (0, MapDelta::default(), MapDelta::default(), MapDelta::default());
        for (t, &(dx, dy, meet)) in walk.iter().enumerate() {
            let t = t as u32;
            at = Cell::new((at.x + dx).clamp(0, length - 1), (at.y + dy).clamp(0, width - 1));
            other = Cell::new((other.x - dx).clamp(0, length - 1), (other.y + dy).clamp(0, width - 1));
            me.observe_fov(&fp, at, t);
            me.record_uav(1, other, t);
            peer.observe_fov(&fp, other, t);
            me.sensed_fov_since(0, published, t, &fp, at, &mut fast);
            me.sensed_since(0, published, t, &mut scan);
            prop_assert_eq!(&fast, &scan);
            published = fast.version;
            if meet {
                peer.delta_since(1, 0, t, &mut full);
                me.merge(&full, t).unwrap();
            }
        }
    }
}

proptest! {
    /// The SIMD tile kernels of the relay and the merges equal their scalar definitions,
    /// stamps drawn from a few values so that ties are common.
    #[test]
    fn the_tile_kernels_equal_their_definitions(
        theirs in prop::collection::vec(0u16..4, TILE_CELLS),
        known in prop::collection::vec(0u16..4, TILE_CELLS),
        extreme in any::<bool>(),
    ) {
        let lift = |v: &[u16]| -> Vec<u16> {
            v.iter().map(|&s| if extreme && s == 3 { u16::MAX } else { s }).collect()
        };
        let (theirs, known) = (lift(&theirs), lift(&known));
        let mut mask: CellMask = 0;
        for c in 0..TILE_CELLS {
            mask |= CellMask::from(theirs[c] > known[c]) << c;
        }
        prop_assert_eq!(newer_cells(&theirs, &known), mask);
        let mut raised = known.clone();
        let changed = raise_stamps(&mut raised, &theirs);
        let max: Vec<u16> = theirs.iter().zip(&known).map(|(a, b)| *a.max(b)).collect();
        prop_assert_eq!(raised, max);
        prop_assert_eq!(changed, mask != 0);
    }
}
