# What the world relays to one UAV at one step: for each peer in communication range
# (d < d_c), the tiles and sighting rows the receiver has not yet had from it.
uint64 mission_id
# The receiving UAV.
uint16 uav
uint32 step
MapTiles[] deltas
# Tag: HMAC-SHA256, truncated, under the receiving UAV's mission key (docs/security.md).
uint8[16] auth
