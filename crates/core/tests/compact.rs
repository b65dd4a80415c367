//! The compact observation (docs/model.md §4.1) holds what its definition says: the header,
//! MC's raw stamps on the grid and 0 off it, and MU and MT as decay levels.

use argus_core::compact::{compact_len, write_compact, HEADER};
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
        events in prop::collection::vec((0u8..3, 0u16..5, 0i32..40, 0i32..40, 0u32..60), 0..40),
        t in 0u32..60,
        (x, y) in (0i32..40, 0i32..40),
        own in 0u16..4,
        uav_decay in 1u32..9,
        target_decay in 1u32..12,
    ) {
        let grid = Grid { length, width };
        let footprint = Footprint::new(FovShape::Disc, 3.0);
        let mut k = Knowledge::new(grid, 4, 5, 11);
        let mut events: Vec<Event> = events.into_iter().filter(|e| e.4 <= t).collect();
        events.sort_by_key(|e| e.4);
        for (kind, id, x, y, step) in events {
            let c = Cell::new(x % length, y % width);
            match kind {
                0 => k.observe_fov(&footprint, c, step),
                1 => k.record_uav(id % 4, c, step),
                _ => k.record_target(id % 5, c, step),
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
        let (uavs, targets) = rest.split_at(plane);
        for i in 0..21 {
            for j in 0..21 {
                let cell = Cell::new(centre.x + i as i32 - 10, centre.y + j as i32 - 10);
                let on_grid = (0..length).contains(&cell.x) && (0..width).contains(&cell.y);
                let inside = (usize::from(header[4])..usize::from(header[5])).contains(&i)
                    && (usize::from(header[6])..usize::from(header[7])).contains(&j);
                prop_assert_eq!(inside, on_grid, "header ranges at ({}, {})", i, j);
                let at = i * 21 + j;
                if !on_grid {
                    prop_assert_eq!((stamps[at], uavs[at], targets[at]), (0, 0, 0));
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
