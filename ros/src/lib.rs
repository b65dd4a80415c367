//! The ROS 2 nodes of Argus over ros2-client/RustDDS: thin adapters that move the
//! `argus_runtime` protocol's messages over DDS topics.
//!
//! - `world_node` ([`world`]): publishes the mission (transient-local), waits for every node,
//!   then drives the lockstep: sensing, tiles, relay, actions, advance, metrics; writes a JSON
//!   report.
//! - `target_sim_node` ([`target_sim`]): the targets, published ahead of the world.
//! - `uav_node` ([`uav`]): one UAV, with its own maps and policy.
//!
//! Topics (REP-144: one namespace per UAV): `/argus/mission`, `/world/metrics` (and
//! `/world/score`, the same figures as `std_msgs/Float64MultiArray`),
//! `/targets/states`, and per UAV `/uav_N/{sensing,inbox,map_tiles,action}`. The domain comes
//! from `ROS_DOMAIN_ID`; DDS uses loopback unless interfaces are named.

pub mod dds;
pub mod mission;
pub mod target_sim;
pub mod uav;
pub mod viz;
pub mod world;
