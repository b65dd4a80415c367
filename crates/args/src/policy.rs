//! What `--policy` / `--policies` name: a baseline ([`PolicySpec`]) or `onnx:PATH`, an
//! exported policy network run by ONNX Runtime.

use anyhow::{Context, Result};
use argus_core::{ActionSelection, MissionConfig, Policy, PolicyFactory};
use argus_onnx::{OnnxModel, OnnxPolicyFactory};
use argus_policies::PolicySpec;
use clap::ValueEnum;
use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;
use std::sync::Arc;

/// Prefix of an ONNX policy on the command line.
pub const ONNX_PREFIX: &str = "onnx:";

/// A policy as named on the command line.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum PolicyArg {
    /// A baseline by name.
    Baseline(PolicySpec),
    /// `onnx:PATH`: a policy model (`obs` `[B,4,21,21]` -> `probs` `[B,9]`).
    Onnx(PathBuf),
}

impl PolicyArg {
    /// Every baseline, as [`PolicySpec::BASELINES`].
    pub fn baselines() -> Vec<PolicyArg> {
        PolicySpec::BASELINES
            .iter()
            .map(|&p| PolicyArg::Baseline(p))
            .collect()
    }

    /// The name used in outputs: the baseline's canonical name, or `onnx:PATH`.
    pub fn name(&self) -> String {
        match self {
            PolicyArg::Baseline(p) => p.name().to_owned(),
            PolicyArg::Onnx(path) => format!("{ONNX_PREFIX}{}", path.display()),
        }
    }

    /// Loads what the policy needs to run (an ONNX model is loaded once and shared).
    pub fn load(&self, exec: Exec) -> Result<LoadedPolicy> {
        Ok(match self {
            PolicyArg::Baseline(p) => LoadedPolicy::Baseline(*p),
            PolicyArg::Onnx(path) => {
                let model = OnnxModel::load(path).context("cannot load ONNX policy")?;
                LoadedPolicy::Onnx(OnnxPolicyFactory {
                    model: Arc::new(model),
                    selection: exec.into(),
                })
            }
        })
    }
}

impl fmt::Display for PolicyArg {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.name())
    }
}

impl FromStr for PolicyArg {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if let Some(path) = s.strip_prefix(ONNX_PREFIX) {
            if path.is_empty() {
                return Err("`onnx:` needs a model path, e.g. onnx:policy.onnx".to_owned());
            }
            return Ok(PolicyArg::Onnx(PathBuf::from(path)));
        }
        s.parse()
            .map(PolicyArg::Baseline)
            .map_err(|e| format!("{e}, or {ONNX_PREFIX}PATH"))
    }
}

/// `--exec`: how an ONNX policy turns probabilities into actions (docs/model.md §5).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ValueEnum)]
pub enum Exec {
    /// Sample from the probabilities.
    #[default]
    Sample,
    /// Take the most probable action.
    Greedy,
}

impl Exec {
    /// The name, as on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Exec::Sample => "sample",
            Exec::Greedy => "greedy",
        }
    }
}

impl From<Exec> for ActionSelection {
    fn from(e: Exec) -> Self {
        match e {
            Exec::Sample => ActionSelection::Sample,
            Exec::Greedy => ActionSelection::Greedy,
        }
    }
}

/// A policy ready to build per-UAV instances.
pub enum LoadedPolicy {
    /// A baseline.
    Baseline(PolicySpec),
    /// An ONNX model shared by every UAV and episode.
    Onnx(OnnxPolicyFactory),
}

impl LoadedPolicy {
    /// Whether missions of `config` can run this policy (an ONNX policy needs `crop = 21` and
    /// the `view_reach` it was trained with).
    pub fn check(&self, config: &MissionConfig) -> Result<()> {
        match self {
            LoadedPolicy::Baseline(_) => Ok(()),
            LoadedPolicy::Onnx(f) => argus_onnx::check_config(&f.model, config)
                .with_context(|| format!("ONNX policy {}", f.model.path().display())),
        }
    }

    /// Whether it is an ONNX policy.
    pub fn is_onnx(&self) -> bool {
        matches!(self, LoadedPolicy::Onnx(_))
    }
}

impl PolicyFactory for LoadedPolicy {
    fn build(&self, config: &MissionConfig, id: u16) -> Box<dyn Policy> {
        match self {
            LoadedPolicy::Baseline(p) => p.build(config, id),
            LoadedPolicy::Onnx(f) => f.build(config, id),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_baselines_and_onnx_paths() {
        assert_eq!(
            "pamts".parse::<PolicyArg>(),
            Ok(PolicyArg::Baseline(PolicySpec::Pamts))
        );
        assert_eq!(
            "onnx:models/p.onnx".parse::<PolicyArg>(),
            Ok(PolicyArg::Onnx("models/p.onnx".into()))
        );
        assert_eq!(
            "onnx:models/p.onnx".parse::<PolicyArg>().unwrap().name(),
            "onnx:models/p.onnx"
        );
        let e = "teleport".parse::<PolicyArg>().unwrap_err();
        assert!(
            e.contains("unknown policy `teleport`") && e.ends_with("or onnx:PATH"),
            "{e}"
        );
        assert!("onnx:".parse::<PolicyArg>().unwrap_err().contains("path"));
    }
}
