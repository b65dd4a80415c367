# Running mission figures after `step` (docs/model.md §7), over steps 1..step and normalised by
# `step` (all 0 at step 0); at the last step they are the mission's final figures.
uint64 mission_id
uint32 step
float64 eta
float64 sigma
float64 beta
# Tag under target_sim_node's mission key, the node that follows this clock (docs/security.md).
uint8[16] auth
