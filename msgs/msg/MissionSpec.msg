# The mission every node runs, published by world_node (transient-local, so that late or
# restarted nodes join): its id, which tags every message, and its configuration as JSON
# (argus_core::MissionConfig: the fields of a scenario file).
uint64 mission_id
string config_json
# Visualization topics (markers, poses, maps) every this many steps; 0: none.
uint32 viz_every
