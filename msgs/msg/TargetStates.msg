# Every target's continuous position at `step`, by target id.
uint64 mission_id
uint32 step
float64[] x
float64[] y
# Tag under target_sim_node's mission key (docs/security.md).
uint8[16] auth
