//! What the command lines of Argus share (`argus`, `world_node`, `uav_node`): the mission
//! from a scenario file with `--set` overrides, and a policy by name (a baseline or
//! `onnx:PATH`).

pub mod policy;
pub mod scenario;

pub use policy::{Exec, LoadedPolicy, PolicyArg, ONNX_PREFIX};
pub use scenario::ScenarioArgs;
