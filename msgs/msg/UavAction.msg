# A UAV's move for the step after `step`: 0 stay, 1..8 the neighbours in lexicographic
# (dx, dy) order (see argus_core::Action).
uint64 mission_id
uint16 uav
# The acting process's incarnation (see MapTiles). The action of a step also acknowledges
# that step's inbox.
uint64 incarnation
uint32 step
uint8 action
# Tag under the acting UAV's mission key (docs/security.md).
uint8[16] auth
