//! The DDS glue the three Argus nodes share, over ros2-client/RustDDS: the participant and
//! its network ([`dds`]), the QoS of each topic and the topic names ([`dds::qos`],
//! [`dds::names`]), joining the mission the world publishes ([`mission`]), and the standard
//! visualization messages and `/tf` ([`viz`]), and the logs on `/rosout` ([`rosout`]). Each node's own loop lives in its crate: `world_node/`,
//! `target_sim_node/`, `uav_node/`.
//!
//! Topics (REP-144: one namespace per UAV): `/argus/mission`, `/world/metrics` (and
//! `/world/score`, the same figures as `std_msgs/Float64MultiArray`),
//! `/targets/states`, and per UAV `/uav_N/{sensing,inbox,map_tiles,action}`. The domain comes
//! from `ROS_DOMAIN_ID`; DDS uses loopback unless interfaces are named.

pub mod dds;
pub mod mission;
pub mod rosout;
pub mod viz;

/// The middleware entities of the backend this build uses: RustDDS by default, Zenoh with the
/// `zenoh` feature (ros2-client's two backends behind the same node code).
#[cfg(not(feature = "zenoh"))]
pub use ros2_client::dds::{Context, Node, Publisher, Subscription};
/// See above.
#[cfg(feature = "zenoh")]
pub use ros2_client::zenoh::{Context, Node, Publisher, Subscription};

/// The middleware this build speaks: `dds` or `zenoh`.
pub const BACKEND: &str = if cfg!(feature = "zenoh") {
    "zenoh"
} else {
    "dds"
};

/// Whether the backend keeps a transient-local history for late joiners (RustDDS does;
/// ros2-client 0.12's Zenoh backend ignores durability, so the world sends its mission spec
/// again every second there).
pub const KEEPS_LATE_JOINER_HISTORY: bool = cfg!(not(feature = "zenoh"));
