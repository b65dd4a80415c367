//! Policies that choose a UAV's move from its own local knowledge ([`argus_core::AgentView`]):
//! the paper's baselines as `docs/baselines.md` reads them, each with its parameters in one
//! struct whose defaults are the ones given there. [`PolicySpec`] names them for the command
//! line.

pub mod acmommt;
pub mod pamts;
pub mod random;

pub use acmommt::{Cmommt, CmommtParams};
pub use pamts::{Pamts, PamtsParams};
pub use random::{RandomIid, RandomWaypoint};

use argus_core::{MissionConfig, Policy, PolicyFactory};
use std::fmt;
use std::str::FromStr;

/// A policy chosen by name, with default parameters.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PolicySpec {
    /// `random` / `random-iid`: a uniform valid action each step.
    RandomIid,
    /// `random-waypoint`: fly to uniform random cells.
    RandomWaypoint,
    /// `a-cmommt`: weighted local force vectors.
    ACmommt,
    /// `p-cmommt`: A-CMOMMT with entropy-based priorities.
    PCmommt,
    /// `pamts`: profit-driven adaptive search.
    Pamts,
}

impl PolicySpec {
    /// Every baseline, in the order the paper's figures list them.
    pub const BASELINES: [PolicySpec; 4] = [
        PolicySpec::ACmommt,
        PolicySpec::PCmommt,
        PolicySpec::Pamts,
        PolicySpec::RandomIid,
    ];

    /// The canonical name.
    pub fn name(self) -> &'static str {
        match self {
            PolicySpec::RandomIid => "random",
            PolicySpec::RandomWaypoint => "random-waypoint",
            PolicySpec::ACmommt => "a-cmommt",
            PolicySpec::PCmommt => "p-cmommt",
            PolicySpec::Pamts => "pamts",
        }
    }
}

impl fmt::Display for PolicySpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// An unknown policy name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown policy `{0}`: expected one of random, random-iid, random-waypoint, a-cmommt, p-cmommt, pamts")]
pub struct UnknownPolicy(pub String);

impl FromStr for PolicySpec {
    type Err = UnknownPolicy;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Ok(match s.to_ascii_lowercase().as_str() {
            "random" | "random-iid" => PolicySpec::RandomIid,
            "random-waypoint" => PolicySpec::RandomWaypoint,
            "a-cmommt" | "acmommt" => PolicySpec::ACmommt,
            "p-cmommt" | "pcmommt" => PolicySpec::PCmommt,
            "pamts" => PolicySpec::Pamts,
            _ => return Err(UnknownPolicy(s.to_owned())),
        })
    }
}

impl PolicyFactory for PolicySpec {
    fn build(&self, config: &MissionConfig, _id: u16) -> Box<dyn Policy> {
        match self {
            PolicySpec::RandomIid => Box::new(RandomIid),
            PolicySpec::RandomWaypoint => Box::new(RandomWaypoint::default()),
            PolicySpec::ACmommt => Box::new(Cmommt::a_cmommt(CmommtParams::for_config(config))),
            PolicySpec::PCmommt => Box::new(Cmommt::p_cmommt(CmommtParams::for_config(config))),
            PolicySpec::Pamts => Box::new(Pamts::new(PamtsParams::default())),
        }
    }
}
