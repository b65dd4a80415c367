//! The trained policy run natively (argus_nn), for evaluation inside the trainer and as the
//! reference the ONNX export is checked against.

use argus_core::{Action, ActionSelection, AgentView, MissionConfig, Policy, PolicyFactory, Rng};
use argus_nn::{softmax, Net, Workspace, ACTIONS, IN_LEN};
use std::sync::Arc;

/// One UAV's instance of a policy net.
pub struct NetPolicy {
    net: Arc<Net>,
    selection: ActionSelection,
    ws: Workspace,
    obs: Vec<f32>,
    probs: Vec<f32>,
}

impl Policy for NetPolicy {
    fn act(&mut self, view: &AgentView<'_>, rng: &mut Rng) -> Action {
        view.write_observation(&mut self.obs);
        self.net.forward(&self.obs, 1, &mut self.ws);
        softmax(self.ws.output(), ACTIONS, &mut self.probs);
        self.selection.choose(&self.probs, rng)
    }
}

/// Builds a [`NetPolicy`] per UAV, all sharing one set of weights.
#[derive(Clone)]
pub struct NetPolicyFactory {
    /// The policy net (9 outputs).
    pub net: Arc<Net>,
    /// Sample or greedy.
    pub selection: ActionSelection,
}

impl PolicyFactory for NetPolicyFactory {
    fn build(&self, _config: &MissionConfig, _id: u16) -> Box<dyn Policy> {
        Box::new(NetPolicy {
            net: self.net.clone(),
            selection: self.selection,
            ws: Workspace::default(),
            obs: vec![0.0; IN_LEN],
            probs: vec![0.0; ACTIONS],
        })
    }
}
