# What one UAV senses at one step, computed by the world (argus_core::Sensing).
uint64 mission_id
uint16 uav
uint32 step
int32 x
int32 y
# Targets whose cell is in the FOV (`step` = this step).
Sighting[] targets
# Other UAVs whose cell is in the FOV.
Sighting[] uavs_in_fov
# Other UAVs within communication range (d < d_c).
Sighting[] uavs_in_range
# Tag under the sensing UAV's mission key (docs/security.md).
uint8[16] auth
