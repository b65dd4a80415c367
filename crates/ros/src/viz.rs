//! What a mission looks like in standard ROS 2 types, in the `map` frame (REP-105; one metre
//! per cell, cell (x, y) centred at (x + 0.5, y + 0.5)): markers of the UAVs, their FOVs,
//! trails and links in range, and the targets; poses; a UAV's merged cell-recency map.

use argus_core::{Cell, FovShape, Knowledge, World};
use argus_msgs::std_types::{
    ColorRGBA, Header, MapMetaData, Marker, MarkerArray, OccupancyGrid, Point, Pose, PoseStamped,
    TFMessage, Time, Transform, TransformStamped, Vector3,
};
use std::collections::VecDeque;

/// The fixed frame of every visualization message.
pub const FRAME: &str = "map";
/// Height at which UAVs are drawn, metres.
pub const UAV_ALTITUDE: f64 = 2.0;
/// Steps after which a cell counts as fully stale in the recency map (value 100).
pub const RECENCY_HORIZON: u32 = 100;

fn header(stamp: Time) -> Header {
    Header {
        stamp,
        frame_id: FRAME.to_owned(),
    }
}

fn centre(c: Cell, z: f64) -> Point {
    Point {
        x: f64::from(c.x) + 0.5,
        y: f64::from(c.y) + 0.5,
        z,
    }
}

fn color(r: f32, g: f32, b: f32, a: f32) -> ColorRGBA {
    ColorRGBA { r, g, b, a }
}

/// A distinct colour per UAV id.
pub fn uav_color(i: usize) -> ColorRGBA {
    const P: [(f32, f32, f32); 6] = [
        (0.12, 0.47, 0.71),
        (0.84, 0.15, 0.16),
        (0.17, 0.63, 0.17),
        (0.58, 0.40, 0.74),
        (1.0, 0.50, 0.05),
        (0.09, 0.75, 0.81),
    ];
    let (r, g, b) = P[i % P.len()];
    color(r, g, b, 1.0)
}

/// The last few UAV cells, for trails.
#[derive(Debug, Default)]
pub struct Trails {
    cells: VecDeque<Vec<Cell>>,
}

impl Trails {
    /// Steps a trail covers.
    pub const LEN: usize = 12;

    /// Appends the current cells.
    pub fn push(&mut self, cells: &[Cell]) {
        self.cells.push_back(cells.to_vec());
        if self.cells.len() > Self::LEN {
            self.cells.pop_front();
        }
    }
}

fn marker(stamp: Time, ns: &str, id: i32, kind: i32) -> Marker {
    Marker {
        header: header(stamp),
        ns: ns.to_owned(),
        id,
        kind,
        action: Marker::ADD,
        ..Marker::default()
    }
}

/// Every marker of the world now: `uavs`, `fov`, `trails`, `links`, `targets` namespaces.
pub fn markers(world: &World, trails: &Trails, stamp: Time) -> MarkerArray {
    let cfg = world.config();
    let cells = world.uav_cells();
    let mut out = vec![Marker {
        action: Marker::DELETEALL,
        ..marker(stamp, "", 0, 0)
    }];
    let r = cfg.sensing_range;
    for (i, &c) in cells.iter().enumerate() {
        let id = i as i32;
        out.push(Marker {
            pose: Pose {
                position: centre(c, UAV_ALTITUDE),
                ..Pose::default()
            },
            scale: Vector3 {
                x: 0.9,
                y: 0.9,
                z: 0.9,
            },
            color: uav_color(i),
            ..marker(stamp, "uavs", id, Marker::SPHERE)
        });
        let kind = match cfg.fov {
            FovShape::Disc => Marker::CYLINDER,
            FovShape::Square => Marker::CUBE,
        };
        out.push(Marker {
            pose: Pose {
                position: centre(c, 0.02),
                ..Pose::default()
            },
            scale: Vector3 {
                x: 2.0 * r + 1.0,
                y: 2.0 * r + 1.0,
                z: 0.04,
            },
            color: ColorRGBA {
                a: 0.25,
                ..uav_color(i)
            },
            ..marker(stamp, "fov", id, kind)
        });
        out.push(Marker {
            scale: Vector3 {
                x: 0.15,
                ..Vector3::default()
            },
            color: ColorRGBA {
                a: 0.7,
                ..uav_color(i)
            },
            points: trails
                .cells
                .iter()
                .map(|t| centre(t[i], UAV_ALTITUDE))
                .collect(),
            ..marker(stamp, "trails", id, Marker::LINE_STRIP)
        });
    }
    let mut links = Vec::new();
    for i in 0..cells.len() {
        for j in i + 1..cells.len() {
            if world.in_range(i, j) {
                links.push(centre(cells[i], UAV_ALTITUDE));
                links.push(centre(cells[j], UAV_ALTITUDE));
            }
        }
    }
    out.push(Marker {
        scale: Vector3 {
            x: 0.1,
            ..Vector3::default()
        },
        color: color(0.0, 0.59, 0.53, 0.9),
        points: links,
        ..marker(stamp, "links", 0, Marker::LINE_LIST)
    });
    let t = world.targets();
    out.push(Marker {
        scale: Vector3 {
            x: 0.7,
            y: 0.7,
            z: 0.7,
        },
        color: color(0.86, 0.0, 0.0, 1.0),
        points: (0..t.len())
            .map(|k| Point {
                x: t.x[k],
                y: t.y[k],
                z: 0.35,
            })
            .collect(),
        colors: world
            .observed_now()
            .iter()
            .map(|&seen| {
                if seen {
                    color(0.86, 0.0, 0.0, 1.0)
                } else {
                    color(1.0, 0.75, 0.0, 1.0)
                }
            })
            .collect(),
        ..marker(stamp, "targets", 0, Marker::SPHERE_LIST)
    });
    MarkerArray { markers: out }
}

/// UAV pose at `cell`.
pub fn pose(cell: Cell, stamp: Time) -> PoseStamped {
    PoseStamped {
        header: header(stamp),
        pose: Pose {
            position: centre(cell, UAV_ALTITUDE),
            ..Pose::default()
        },
    }
}

/// The frame of UAV `i` (child of [`FRAME`] on `/tf`).
pub fn uav_frame(i: usize) -> String {
    format!("uav_{i}")
}

/// `/tf`: `map` -> `uav_N` for every UAV, at its pose.
pub fn transforms(cells: &[Cell], stamp: Time) -> TFMessage {
    TFMessage {
        transforms: cells
            .iter()
            .enumerate()
            .map(|(i, &c)| {
                let p = centre(c, UAV_ALTITUDE);
                TransformStamped {
                    header: header(stamp),
                    child_frame_id: uav_frame(i),
                    transform: Transform {
                        translation: Vector3 {
                            x: p.x,
                            y: p.y,
                            z: p.z,
                        },
                        ..Transform::default()
                    },
                }
            })
            .collect(),
    }
}

/// A UAV's merged cell-recency map at step `now`: the age of each cell's last observation in
/// steps (0 = seen now) clipped at [`RECENCY_HORIZON`] and scaled to 0..=100; -1 = never seen.
pub fn recency_map(knowledge: &Knowledge, now: u32, stamp: Time) -> OccupancyGrid {
    let cells = knowledge.cells();
    let grid = cells.grid();
    let (l, w) = (grid.length, grid.width);
    let mut data = Vec::with_capacity((l * w) as usize);
    for y in 0..w {
        for x in 0..l {
            data.push(match cells.last_seen(Cell::new(x, y)) {
                None => -1,
                Some(s) => {
                    (now.saturating_sub(s).min(RECENCY_HORIZON) * 100 / RECENCY_HORIZON) as i8
                }
            });
        }
    }
    OccupancyGrid {
        header: header(stamp),
        info: MapMetaData {
            map_load_time: stamp,
            resolution: 1.0,
            width: l as u32,
            height: w as u32,
            origin: Pose::default(),
        },
        data,
    }
}

#[cfg(test)]
mod rviz_config {
    use crate::dds::names;

    /// `launch_scripts/argus.rviz` shows only topics the nodes publish, in the frame they use.
    #[test]
    fn the_rviz_config_names_the_published_topics_and_the_fixed_frame() {
        let text = include_str!("../../../launch_scripts/argus.rviz");
        let published: Vec<String> = [names::MARKERS.to_owned(), names::TF.to_owned()]
            .into_iter()
            .chain((0..2).flat_map(|i| [names::map(i), names::pose(i)]))
            .collect();
        let topics: Vec<&str> = text
            .lines()
            .filter_map(|l| l.trim().strip_prefix("Value: /"))
            .collect();
        assert!(topics.len() >= 4, "{topics:?}");
        for t in topics {
            let t = format!("/{t}");
            assert!(published.contains(&t), "{t} is not published");
        }
        assert!(text.contains(&format!("Fixed Frame: {}", super::FRAME)));
        assert!(text.contains("rviz_default_plugins/TF"));
    }
}
