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
