# A UAV's map delta (argus_core::MapDelta): the tiles of its cell-recency map that changed
# since a version, with their versions, and the sightings of the rows that changed.
uint64 mission_id
# The UAV whose knowledge this is.
uint16 from_uav
# The sender process's incarnation (drawn at its start; a restarted uav_node has a new one).
# 0 in the deltas the world relays.
uint64 incarnation
uint32 step
# Highest tile version of the sender when the delta was taken.
uint32 version
uint32[] tile_ids
uint32[] tile_versions
# 16 raw stamps (step + 1, 0 = never) per 4 x 4 tile, row-major within the tile.
uint16[] stamps
Sighting[] uav_sightings
Sighting[] target_sightings
# Tag: HMAC-SHA256, truncated, under the sending UAV's mission key (docs/security.md);
# all zero in the deltas relayed inside an Inbox, which the Inbox's tag covers.
uint8[16] auth
