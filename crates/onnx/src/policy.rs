//! An ONNX policy as an [`argus_core::Policy`], one loaded model shared by every UAV.

use crate::runtime::OnnxModel;
use crate::Error;
use argus_core::{Action, ActionSelection, AgentView, MissionConfig, Policy, PolicyFactory, Rng};
use argus_nn::{ACTIONS, IN_LEN, IN_SIDE};
use std::sync::Arc;

/// One UAV's ONNX policy: writes o_t, runs the model at batch 1, picks the action with
/// `selection`.
#[derive(Debug)]
pub struct OnnxPolicy {
    model: Arc<OnnxModel>,
    selection: ActionSelection,
    obs: Vec<f32>,
    probs: [f32; ACTIONS],
}

impl OnnxPolicy {
    /// A policy over `model`.
    pub fn new(model: Arc<OnnxModel>, selection: ActionSelection) -> Self {
        Self {
            model,
            selection,
            obs: vec![0.0; IN_LEN],
            probs: [0.0; ACTIONS],
        }
    }
}

impl Policy for OnnxPolicy {
    /// Panics if the model fails to run (its signature was checked when it was loaded).
    fn act(&mut self, view: &AgentView<'_>, rng: &mut Rng) -> Action {
        view.write_observation(&mut self.obs);
        if let Err(e) = self.model.probs_into(&self.obs, 1, &mut self.probs) {
            panic!("ONNX policy {}: {e}", self.model.path().display());
        }
        self.selection.choose(&self.probs, rng)
    }
}

/// Builds [`OnnxPolicy`]s that share one model.
#[derive(Clone, Debug)]
pub struct OnnxPolicyFactory {
    /// The shared model.
    pub model: Arc<OnnxModel>,
    /// How probabilities become actions (docs/model.md §5, `exec`).
    pub selection: ActionSelection,
}

impl OnnxPolicyFactory {
    /// A factory for missions of `config`, which must fit the network ([`check_config`]).
    pub fn for_config(
        model: Arc<OnnxModel>,
        selection: ActionSelection,
        config: &MissionConfig,
    ) -> Result<Self, Error> {
        check_config(&model, config)?;
        Ok(Self { model, selection })
    }
}

/// Whether missions of `config` fit `model`: `crop` must be 21 (the network's input side) and
/// the crop must reach as far as the observations the model was trained on
/// ([`OnnxModel::view_reach`]).
pub fn check_config(model: &OnnxModel, config: &MissionConfig) -> Result<(), Error> {
    if config.crop as usize != IN_SIDE {
        return Err(Error::Config(format!(
            "an ONNX policy takes a 4x{IN_SIDE}x{IN_SIDE} observation, so `crop` must be \
             {IN_SIDE}; this mission has crop = {}",
            config.crop
        )));
    }
    if config.view_reach() != model.view_reach() {
        return Err(Error::Config(format!(
            "{} was trained on crops reaching {} cells from the UAV, so `view_reach` must be \
             {}; this mission's crop reaches {} (view_reach = {})",
            model.path().display(),
            model.view_reach(),
            model.view_reach(),
            config.view_reach(),
            config.view_reach
        )));
    }
    Ok(())
}

impl PolicyFactory for OnnxPolicyFactory {
    /// Panics if `config` fails [`check_config`].
    fn build(&self, config: &MissionConfig, _id: u16) -> Box<dyn Policy> {
        if let Err(e) = check_config(&self.model, config) {
            panic!("{e}");
        }
        Box::new(OnnxPolicy::new(self.model.clone(), self.selection))
    }
}
