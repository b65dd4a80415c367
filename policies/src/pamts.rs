//! PAMTS (placeholder while being written).
use argus_core::{Action, AgentView, Policy, Rng};
/// Parameters.
#[derive(Clone, Copy, Debug, Default)]
pub struct PamtsParams;
/// Policy.
pub struct Pamts;
impl Pamts {
    /// New.
    pub fn new(_p: PamtsParams) -> Self { Self }
}
impl Policy for Pamts {
    fn act(&mut self, _v: &AgentView<'_>, _r: &mut Rng) -> Action { Action::STAY }
}
