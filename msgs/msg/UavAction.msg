# A UAV's move for the step after `step`: 0 stay, 1..8 the neighbours in lexicographic
# (dx, dy) order (see argus_core::Action).
uint64 mission_id
uint16 uav
uint32 step
uint8 action
