# Running mission figures after `step` (spec §7), normalised by the mission length T.
uint64 mission_id
uint32 step
float64 eta
float64 sigma
float64 beta
