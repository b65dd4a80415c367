# A UAV's map delta (argus_core::MapDelta): cells of the tiles of its cell-recency map (what
# its sensing changed, or what the relay has new for a receiver), and sightings.
uint64 mission_id
# The UAV whose knowledge this is.
uint16 from_uav
# The sender process's incarnation (drawn at its start; a restarted uav_node has a new one).
# 0 in the deltas the world relays.
uint64 incarnation
uint32 step
# Highest tile version of the sender when the delta was taken (the relay's mirror of the
# sender takes it for what changes).
uint32 version
uint32[] tile_ids
# Per tile: which of its 64 cells (8 x 8, row-major) follow in `stamps`: bit i for cell i.
uint64[] tile_masks
# The raw stamps (step + 1, 0 = never) of the selected cells, tile after tile, in cell order.
uint16[] stamps
Sighting[] uav_sightings
Sighting[] target_sightings
# The sender's own account since its previous MapTiles (0 and false in relayed deltas): how
# many steps' sensing it did not take in between, and whether it left the inbox of its
# previous sensing untaken (so it merged nothing and did not act at that step). The world
# records both among its misses, so that the in-process replay does what the UAV did.
uint32 unsensed_steps
bool inbox_skipped
# Tag: HMAC-SHA256, truncated, under the sending UAV's mission key (docs/security.md);
# all zero in the deltas relayed inside an Inbox, which the Inbox's tag covers.
uint8[16] auth
