//! Every message type's name and `ros2msg` schema ([`RosType`]), and serde mirrors of the
//! standard ROS 2 messages the nodes publish (ROS 2 Jazzy/Kilted field order), so that a
//! mission can be watched with the stock tools (RViz, Foxglove, `ros2 topic echo`) without the
//! Argus interface package.

use serde::{Deserialize, Serialize};

/// A ROS 2 message type: its name and its definition as written in a `.msg` file.
pub trait RosType {
    /// `pkg/msg/Name`.
    const TYPE: &'static str;
    /// The `.msg` text of the type itself.
    const DEFINITION: &'static str;
    /// The types its fields use, each with its own definition, in dependency order.
    fn dependencies() -> Vec<(&'static str, &'static str)>;

    /// The ros2msg schema (MCAP, rosbag2): the definition, then every dependency after a
    /// separator line and `MSG: pkg/Name`.
    fn schema() -> String {
        let mut s = Self::DEFINITION.to_owned();
        for (name, def) in Self::dependencies() {
            s.push_str("\n================================================================================\nMSG: ");
            s.push_str(&name.replace("/msg/", "/"));
            s.push('\n');
            s.push_str(def);
        }
        s
    }

    /// The package and the message name.
    fn package_and_name() -> (&'static str, &'static str) {
        Self::TYPE.split_once("/msg/").unwrap_or(("", Self::TYPE))
    }
}

macro_rules! ros_type {
    ($t:ty, $name:literal, $def:expr, [$($dep:ty),*]) => {
        impl RosType for $t {
            const TYPE: &'static str = $name;
            const DEFINITION: &'static str = $def;
            #[allow(unused_mut)]
            fn dependencies() -> Vec<(&'static str, &'static str)> {
                let mut out: Vec<(&'static str, &'static str)> = Vec::new();
                $(
                    for d in <$dep as RosType>::dependencies() {
                        if !out.contains(&d) {
                            out.push(d);
                        }
                    }
                    let me = (<$dep as RosType>::TYPE, <$dep as RosType>::DEFINITION);
                    if !out.contains(&me) {
                        out.push(me);
                    }
                )*
                out
            }
        }
    };
}

/// `builtin_interfaces/msg/Time`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds.
    pub nanosec: u32,
}

impl Time {
    /// The wall clock now.
    pub fn now() -> Self {
        let d = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap_or_default();
        Self {
            sec: d.as_secs() as i32,
            nanosec: d.subsec_nanos(),
        }
    }

    /// Nanoseconds since the epoch.
    pub fn nanos(self) -> u64 {
        self.sec as u64 * 1_000_000_000 + u64::from(self.nanosec)
    }
}

/// `builtin_interfaces/msg/Duration`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Duration {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds.
    pub nanosec: u32,
}

/// `std_msgs/msg/Header`.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Header {
    /// Time stamp.
    pub stamp: Time,
    /// Frame (REP-105: `map` for the mission grid).
    pub frame_id: String,
}

/// `std_msgs/msg/ColorRGBA`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ColorRGBA {
    /// Red.
    pub r: f32,
    /// Green.
    pub g: f32,
    /// Blue.
    pub b: f32,
    /// Alpha.
    pub a: f32,
}

/// `std_msgs/msg/MultiArrayDimension`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiArrayDimension {
    /// Label of the dimension.
    pub label: String,
    /// Its size.
    pub size: u32,
    /// Its stride.
    pub stride: u32,
}

/// `std_msgs/msg/MultiArrayLayout`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiArrayLayout {
    /// The dimensions.
    pub dim: Vec<MultiArrayDimension>,
    /// Padding elements at the front of `data`.
    pub data_offset: u32,
}

/// `std_msgs/msg/Float64MultiArray`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Float64MultiArray {
    /// The layout.
    pub layout: MultiArrayLayout,
    /// The values.
    pub data: Vec<f64>,
}

impl Float64MultiArray {
    /// One row of `mission`'s figures: a 1 x n array whose first dimension is labelled with
    /// the mission and whose second names the entries (`labels` joined by `,`).
    pub fn of_mission(mission: &str, labels: &[&str], data: Vec<f64>) -> Self {
        let n = data.len() as u32;
        Self {
            layout: MultiArrayLayout {
                dim: vec![
                    MultiArrayDimension {
                        label: mission.to_owned(),
                        size: 1,
                        stride: n,
                    },
                    MultiArrayDimension {
                        label: labels.join(","),
                        size: n,
                        stride: n,
                    },
                ],
                data_offset: 0,
            },
            data,
        }
    }
}

/// `geometry_msgs/msg/Point`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `geometry_msgs/msg/Vector3`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `geometry_msgs/msg/Quaternion`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Self {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

/// `geometry_msgs/msg/Pose`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Position.
    pub position: Point,
    /// Orientation.
    pub orientation: Quaternion,
}

/// `geometry_msgs/msg/PoseStamped`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseStamped {
    /// Header.
    pub header: Header,
    /// Pose.
    pub pose: Pose,
}

/// `geometry_msgs/msg/Transform`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Transform {
    /// Translation.
    pub translation: Vector3,
    /// Rotation.
    pub rotation: Quaternion,
}

/// `geometry_msgs/msg/TransformStamped`: `header.frame_id` -> `child_frame_id`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TransformStamped {
    /// Header (the parent frame).
    pub header: Header,
    /// The child frame.
    pub child_frame_id: String,
    /// The child's pose in the parent frame.
    pub transform: Transform,
}

/// `tf2_msgs/msg/TFMessage`, the type of `/tf`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TFMessage {
    /// Transforms.
    pub transforms: Vec<TransformStamped>,
}

/// `nav_msgs/msg/MapMetaData`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MapMetaData {
    /// When the map was loaded.
    pub map_load_time: Time,
    /// Metres per cell.
    pub resolution: f32,
    /// Cells along x.
    pub width: u32,
    /// Cells along y.
    pub height: u32,
    /// Pose of cell (0, 0)'s corner.
    pub origin: Pose,
}

/// `nav_msgs/msg/OccupancyGrid`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct OccupancyGrid {
    /// Header.
    pub header: Header,
    /// Geometry.
    pub info: MapMetaData,
    /// Row-major (y rows of x), 0..=100, or -1 for unknown.
    pub data: Vec<i8>,
}

/// `sensor_msgs/msg/CompressedImage`.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CompressedImage {
    /// Header.
    pub header: Header,
    /// Format.
    pub format: String,
    /// Bytes.
    pub data: Vec<u8>,
}

/// `visualization_msgs/msg/UVCoordinate`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct UVCoordinate {
    /// u.
    pub u: f32,
    /// v.
    pub v: f32,
}

/// `visualization_msgs/msg/MeshFile`.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct MeshFile {
    /// File name.
    pub filename: String,
    /// Contents.
    pub data: Vec<u8>,
}

/// `visualization_msgs/msg/Marker`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Marker {
    /// Header.
    pub header: Header,
    /// Namespace.
    pub ns: String,
    /// Id within the namespace.
    pub id: i32,
    /// Shape (`Marker::SPHERE`, ...).
    #[serde(rename = "type")]
    pub kind: i32,
    /// `Marker::ADD`, ...
    pub action: i32,
    /// Pose.
    pub pose: Pose,
    /// Scale.
    pub scale: Vector3,
    /// Colour.
    pub color: ColorRGBA,
    /// How long the marker lives (0: until replaced).
    pub lifetime: Duration,
    /// Whether it follows its frame.
    pub frame_locked: bool,
    /// Points (lines, lists).
    pub points: Vec<Point>,
    /// Per-point colours.
    pub colors: Vec<ColorRGBA>,
    /// Texture.
    pub texture_resource: String,
    /// Texture image.
    pub texture: CompressedImage,
    /// Texture coordinates.
    pub uv_coordinates: Vec<UVCoordinate>,
    /// Text.
    pub text: String,
    /// Mesh.
    pub mesh_resource: String,
    /// Mesh file.
    pub mesh_file: MeshFile,
    /// Mesh materials.
    pub mesh_use_embedded_materials: bool,
}

impl Marker {
    /// `CUBE`.
    pub const CUBE: i32 = 1;
    /// `SPHERE`.
    pub const SPHERE: i32 = 2;
    /// `CYLINDER`.
    pub const CYLINDER: i32 = 3;
    /// `LINE_STRIP`.
    pub const LINE_STRIP: i32 = 4;
    /// `LINE_LIST`.
    pub const LINE_LIST: i32 = 5;
    /// `SPHERE_LIST`.
    pub const SPHERE_LIST: i32 = 7;
    /// `ADD` (add or modify).
    pub const ADD: i32 = 0;
    /// `DELETEALL`.
    pub const DELETEALL: i32 = 3;
}

/// `visualization_msgs/msg/MarkerArray`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MarkerArray {
    /// Markers.
    pub markers: Vec<Marker>,
}

ros_type!(
    Time,
    "builtin_interfaces/msg/Time",
    "int32 sec\nuint32 nanosec\n",
    []
);
ros_type!(
    Duration,
    "builtin_interfaces/msg/Duration",
    "int32 sec\nuint32 nanosec\n",
    []
);
ros_type!(
    Header,
    "std_msgs/msg/Header",
    "builtin_interfaces/Time stamp\nstring frame_id\n",
    [Time]
);
ros_type!(
    ColorRGBA,
    "std_msgs/msg/ColorRGBA",
    "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n",
    []
);
ros_type!(
    MultiArrayDimension,
    "std_msgs/msg/MultiArrayDimension",
    "string label\nuint32 size\nuint32 stride\n",
    []
);
ros_type!(
    MultiArrayLayout,
    "std_msgs/msg/MultiArrayLayout",
    "MultiArrayDimension[] dim\nuint32 data_offset\n",
    [MultiArrayDimension]
);
ros_type!(
    Float64MultiArray,
    "std_msgs/msg/Float64MultiArray",
    "MultiArrayLayout layout\nfloat64[] data\n",
    [MultiArrayLayout]
);
ros_type!(
    Point,
    "geometry_msgs/msg/Point",
    "float64 x\nfloat64 y\nfloat64 z\n",
    []
);
ros_type!(
    Vector3,
    "geometry_msgs/msg/Vector3",
    "float64 x\nfloat64 y\nfloat64 z\n",
    []
);
ros_type!(
    Quaternion,
    "geometry_msgs/msg/Quaternion",
    "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
    []
);
ros_type!(
    Pose,
    "geometry_msgs/msg/Pose",
    "Point position\nQuaternion orientation\n",
    [Point, Quaternion]
);
ros_type!(
    PoseStamped,
    "geometry_msgs/msg/PoseStamped",
    "std_msgs/Header header\nPose pose\n",
    [Header, Pose]
);
ros_type!(
    Transform,
    "geometry_msgs/msg/Transform",
    "Vector3 translation\nQuaternion rotation\n",
    [Vector3, Quaternion]
);
ros_type!(
    TransformStamped,
    "geometry_msgs/msg/TransformStamped",
    "std_msgs/Header header\nstring child_frame_id\nTransform transform\n",
    [Header, Transform]
);
ros_type!(
    TFMessage,
    "tf2_msgs/msg/TFMessage",
    "geometry_msgs/TransformStamped[] transforms\n",
    [TransformStamped]
);
ros_type!(MapMetaData, "nav_msgs/msg/MapMetaData", "builtin_interfaces/Time map_load_time\nfloat32 resolution\nuint32 width\nuint32 height\ngeometry_msgs/Pose origin\n", [Time, Pose]);
ros_type!(
    OccupancyGrid,
    "nav_msgs/msg/OccupancyGrid",
    "std_msgs/Header header\nMapMetaData info\nint8[] data\n",
    [Header, MapMetaData]
);
ros_type!(
    CompressedImage,
    "sensor_msgs/msg/CompressedImage",
    "std_msgs/Header header\nstring format\nuint8[] data\n",
    [Header]
);
ros_type!(
    UVCoordinate,
    "visualization_msgs/msg/UVCoordinate",
    "float32 u\nfloat32 v\n",
    []
);
ros_type!(
    MeshFile,
    "visualization_msgs/msg/MeshFile",
    "string filename\nuint8[] data\n",
    []
);
ros_type!(
    Marker,
    "visualization_msgs/msg/Marker",
    "std_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\ngeometry_msgs/Pose pose\ngeometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\nbuiltin_interfaces/Duration lifetime\nbool frame_locked\ngeometry_msgs/Point[] points\nstd_msgs/ColorRGBA[] colors\nstring texture_resource\nsensor_msgs/CompressedImage texture\nUVCoordinate[] uv_coordinates\nstring text\nstring mesh_resource\nMeshFile mesh_file\nbool mesh_use_embedded_materials\n",
    [Header, Pose, Vector3, ColorRGBA, Duration, Point, CompressedImage, UVCoordinate, MeshFile]
);
ros_type!(
    MarkerArray,
    "visualization_msgs/msg/MarkerArray",
    "Marker[] markers\n",
    [Marker]
);

// The Argus interface package: its .msg files are the definitions.
ros_type!(
    crate::SightingMsg,
    "argus_msgs/msg/Sighting",
    include_str!("../msg/Sighting.msg"),
    []
);
ros_type!(
    crate::MapTilesMsg,
    "argus_msgs/msg/MapTiles",
    include_str!("../msg/MapTiles.msg"),
    [crate::SightingMsg]
);
ros_type!(
    crate::SensingMsg,
    "argus_msgs/msg/Sensing",
    include_str!("../msg/Sensing.msg"),
    [crate::SightingMsg]
);
ros_type!(
    crate::UavActionMsg,
    "argus_msgs/msg/UavAction",
    include_str!("../msg/UavAction.msg"),
    []
);
ros_type!(
    crate::TargetStatesMsg,
    "argus_msgs/msg/TargetStates",
    include_str!("../msg/TargetStates.msg"),
    []
);
ros_type!(
    crate::MissionMetricsMsg,
    "argus_msgs/msg/MissionMetrics",
    include_str!("../msg/MissionMetrics.msg"),
    []
);
ros_type!(
    crate::InboxMsg,
    "argus_msgs/msg/Inbox",
    include_str!("../msg/Inbox.msg"),
    [crate::MapTilesMsg]
);
ros_type!(
    crate::MissionSpecMsg,
    "argus_msgs/msg/MissionSpec",
    include_str!("../msg/MissionSpec.msg"),
    []
);

#[cfg(feature = "ros2")]
macro_rules! messages {
    ($($t:ty),*) => { $(impl ros2_client::Message for $t {})* };
}
#[cfg(feature = "ros2")]
messages!(
    Float64MultiArray,
    PoseStamped,
    OccupancyGrid,
    MarkerArray,
    TFMessage
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schemas_list_every_dependency_once_after_the_type() {
        let s = MarkerArray::schema();
        assert!(s.starts_with("Marker[] markers\n"));
        for dep in [
            "visualization_msgs/Marker",
            "std_msgs/Header",
            "builtin_interfaces/Time",
            "geometry_msgs/Point",
            "sensor_msgs/CompressedImage",
        ] {
            assert_eq!(
                s.matches(&format!("MSG: {dep}\n")).count(),
                1,
                "{dep} in {s}"
            );
        }
        let time = s.find("MSG: builtin_interfaces/Time").unwrap();
        let header = s.find("MSG: std_msgs/Header").unwrap();
        assert!(time < header, "dependencies come before their users");
        assert_eq!(
            PoseStamped::package_and_name(),
            ("geometry_msgs", "PoseStamped")
        );
    }
}
