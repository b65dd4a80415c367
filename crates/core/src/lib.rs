//! The domain model of CMUOMMT (cooperative multi-UAV observation of multiple moving targets)
//! as `docs/model.md` describes it: grid, FOV, targets, the four observation-history maps
//! as timestamps, their tiles and deltas, observation crops, reward, metrics, and an
//! in-process simulator. No ROS, no async, no file I/O: the nodes and the trainer build on it.

pub mod agent;
pub mod compact;
pub mod config;
pub mod geometry;
pub mod maps;
pub mod metrics;
pub mod policy;
pub mod relay;
pub mod reward;
pub mod rng;
pub mod sensing;
pub mod sim;
pub mod sweep;
pub mod targets;
pub mod world;

pub use agent::Agent;
pub use config::{
    ConfigError, FovShape, MissionConfig, RewardWeights, TargetMotion, TrackingCredit,
    MAX_VIEW_REACH,
};
pub use geometry::{Action, Cell, Footprint, Grid};
pub use maps::{Knowledge, MapDelta, Sighting};
pub use metrics::{EpisodeMetrics, Estimate, MetricsSummary};
pub use policy::{ActionSelection, AgentView, Policy, PolicyFactory};
pub use reward::RewardTerms;
pub use rng::Rng;
pub use sensing::Sensing;
pub use sim::{evaluate, evaluate_with, Episode, Mission, VecMission};
pub use world::{TargetSim, World};
