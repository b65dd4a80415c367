# The mission every node runs, published by world_node (transient-local, so that late or
# restarted nodes join): its id, which tags every message, and its configuration as JSON
# (argus_core::MissionConfig: the fields of a scenario file).
uint64 mission_id
# The mission's name: a node joins only the mission it was started for.
string mission
string config_json
# Visualization topics (markers, poses, maps) every this many steps; 0: none.
uint32 viz_every
# One 16-byte tag per node, under its mission key: the UAVs by id, then target_sim_node
# (docs/security.md).
uint8[] auth
