//! A-CMOMMT and P-CMOMMT (placeholder while being written).
use argus_core::{Action, AgentView, MissionConfig, Policy, Rng};
/// Parameters.
#[derive(Clone, Copy, Debug)]
pub struct CmommtParams;
impl CmommtParams {
    /// For a config.
    pub fn for_config(_c: &MissionConfig) -> Self { Self }
}
/// Policy.
pub struct Cmommt;
impl Cmommt {
    /// A.
    pub fn a_cmommt(_p: CmommtParams) -> Self { Self }
    /// P.
    pub fn p_cmommt(_p: CmommtParams) -> Self { Self }
}
impl Policy for Cmommt {
    fn act(&mut self, _v: &AgentView<'_>, _r: &mut Rng) -> Action { Action::STAY }
}
