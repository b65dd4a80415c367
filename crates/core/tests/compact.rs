//! The compact observation (docs/model.md §4.1) holds what its definition says: the header,
//! MC's raw stamps on the grid and 0 off it, and MU and MT as decay levels, listed as
//! (pixel, level) pairs or, when the list does not fit, as dense planes.

use argus_core::compact::{compact_len, write_compact, DENSE, HEADER};
use argus_core::geometry::{Cell, Footprint, Grid};
use argus_core::maps::{Knowledge, ObsParams};
use argus_core::FovShape;
use proptest::prelude::*;

/// One event: kind (0 sensing, 1 a UAV sighting, 2 a target sighting), id, cell, step.
type Event = (u8, u16, i32, i32, u32);

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]
    #[test]
    fn compact_planes_hold_their_definition(
        length in 1i32..40,
        width in 1i32..40,
        events in prop::collection::vec((0u8..3, 0u16..40, 0i32..40, 0i32..40, 0u32..60), 0..300),
        t in 0u32..60,
        (x, y) in (0i32..40, 0i32..40),
        own in 0u16..4,
        uav_decay in 1u32..9,
        target_decay in 1u32..12,
    ) {
        let grid = Grid { length, width };
        let footprint = Footprint::new(FovShape::Disc, 3.0);
        // Up to 40 targets in 11 steps: enough sightings in a small grid to overflow the list.
        let mut k = Knowledge::new(grid, 4, 40, 11);
        let mut events: Vec<Event> = events.into_iter().filter(|e| e.4 <= t).collect();
        events.sort_by_key(|e| e.4);
        for (kind, id, x, y, step) in events {
            let c = Cell::new(x % length, y % width);
            match kind {
                0 => k.observe_fov(&footprint, c, step),
                1 => k.record_uav(id % 4, c, step),
                _ => k.record_target(id, c, step),
            }
        }
        let p = ObsParams { crop: 21, uav_decay, target_decay, reach: 10 };
        let centre = Cell::new(x % length, y % width);
        let mut out = vec![u16::MAX; compact_len(21)];
        write_compact(&k, own, centre, t, p, &mut out);

        let header = &out[..HEADER];
        prop_assert_eq!(u32::from(header[0]) | u32::from(header[1]) << 16, t);
        prop_assert_eq!((u32::from(header[2]), u32::from(header[3])), (uav_decay, target_decay));
        let plane = 21 * 21;
        let (stamps, rest) = out[HEADER..].split_at(plane);
        let (uavs, targets) = levels(header, rest, plane);
        let listed = usize::from(header[8]) + usize::from(header[9]);
        prop_assert!(header[8] == DENSE || listed <= plane, "the list fits");
        for i in 0..21 {
            for j in 0..21 {
                let cell = Cell::new(centre.x + i as i32 - 10, centre.y + j as i32 - 10);
                let on_grid = (0..length).contains(&cell.x) && (0..width).contains(&cell.y);
                let inside = (usize::from(header[4])..usize::from(header[5])).contains(&i)
                    && (usize::from(header[6])..usize::from(header[7])).contains(&j);
                prop_assert_eq!(inside, on_grid, "header ranges at ({}, {})", i, j);
                let at = i * 21 + j;
                if !on_grid {
                    prop_assert_eq!(stamps[at], 0);
                    continue;
                }
                let raw = k.cells().last_seen(cell).map_or(0, |s| s as u16 + 1);
                prop_assert_eq!(stamps[at], raw, "stamp at ({}, {})", i, j);
                prop_assert!(u32::from(uavs[at]) <= uav_decay);
                prop_assert!(u32::from(targets[at]) <= target_decay);
                prop_assert_eq!(
                    f32::from(uavs[at]) / uav_decay as f32,
                    k.uav_value(own, cell, t, uav_decay),
                    "UAV level at ({}, {})", i, j
                );
                prop_assert_eq!(
                    f32::from(targets[at]) / target_decay as f32,
                    k.target_value(cell, t, target_decay),
                    "target level at ({}, {})", i, j
                );
            }
        }
    }
}

/// The MU and MT level planes of a sample's sightings (the part after the stamps): the dense
/// planes as they are, or the largest listed level at each pixel (0 for none).
fn levels(header: &[u16], sightings: &[u16], plane: usize) -> (Vec<u16>, Vec<u16>) {
    if header[8] == DENSE {
        assert_eq!(header[9], DENSE, "both kinds dense or both listed");
        return (sightings[..plane].to_vec(), sightings[plane..].to_vec());
    }
    let (uav_pairs, target_pairs) = (usize::from(header[8]), usize::from(header[9]));
    let (uavs, rest) = sightings.split_at(2 * uav_pairs);
    let planes = [uavs, &rest[..2 * target_pairs]].map(|pairs| {
        let mut levels = vec![0u16; plane];
        for pair in pairs.chunks_exact(2) {
            let at = usize::from(pair[0]);
            assert!(at < plane, "a listed pixel on the crop");
            assert!(pair[1] > 0, "a listed sighting is live");
            levels[at] = levels[at].max(pair[1]);
        }
        levels
    });
    let [u, t] = planes;
    (u, t)
}

#[test]
fn a_foveal_crop_has_no_compact_form() {
    let p = ObsParams {
        crop: 21,
        uav_decay: 5,
        target_decay: 10,
        reach: 10,
    };
    assert!(argus_core::compact::has_compact_form(p));
    assert!(!argus_core::compact::has_compact_form(ObsParams {
        reach: 20,
        ..p
    }));
    assert!(!argus_core::compact::has_compact_form(ObsParams {
        uav_decay: 70_000,
        ..p
    }));
}

#[test]
fn a_crowded_crop_falls_back_to_dense_planes_and_expands_to_the_same_floats() {
    let grid = Grid {
        length: 30,
        width: 30,
    };
    let (ids, t, centre) = (600u16, 7u32, Cell::new(15, 15));
    let p = ObsParams {
        crop: 21,
        uav_decay: 5,
        target_decay: 8,
        reach: 10,
    };
    let mut k = Knowledge::new(grid, 3, usize::from(ids), 8);
    k.record_uav(1, Cell::new(14, 16), t);
    k.record_target(3, Cell::new(20, 9), t - 2);
    let mut listed = vec![0u16; compact_len(21)];
    write_compact(&k, 0, centre, t, p, &mut listed);
    assert_eq!((listed[8], listed[9]), (1, 1), "two sightings are listed");
    let mut few = vec![0.0f32; 4 * 441];
    argus_core::compact::expand(&listed, &mut few);

    // 600 targets at each of steps 4..=7 inside the crop: far more pairs than fit.
    for step in 4..=t {
        for id in 0..ids {
            let (i, s) = (i32::from(id), step as i32);
            k.record_target(
                id,
                Cell::new(5 + (i * 7 + s) % 21, 5 + (i / 21 + s) % 21),
                step,
            );
        }
    }
    let mut dense = vec![0u16; compact_len(21)];
    write_compact(&k, 0, centre, t, p, &mut dense);
    assert_eq!((dense[8], dense[9]), (DENSE, DENSE));
    let mut floats = vec![f32::NAN; 4 * 441];
    argus_core::compact::expand(&dense, &mut floats);
    for kk in 0..21 {
        for l in 0..21 {
            let c = Cell::new(centre.x + kk - 10, centre.y + l - 10);
            let at = (kk * 21 + l) as usize;
            assert_eq!(floats[2 * 441 + at], k.uav_value(0, c, t, 5), "MU at {c:?}");
            assert_eq!(floats[3 * 441 + at], k.target_value(c, t, 8), "MT at {c:?}");
        }
    }

    // A listed sample written over the dense one expands as it did into a fresh buffer: the
    // values past the list are not read.
    let mut again = Knowledge::new(grid, 3, usize::from(ids), 8);
    again.record_uav(1, Cell::new(14, 16), t);
    again.record_target(3, Cell::new(20, 9), t - 2);
    write_compact(&again, 0, centre, t, p, &mut dense);
    assert_eq!((dense[8], dense[9]), (1, 1));
    let mut reused = vec![f32::NAN; 4 * 441];
    argus_core::compact::expand(&dense, &mut reused);
    assert_eq!(
        reused.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        few.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
    );
}
