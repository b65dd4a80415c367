# Object `id` (a UAV or a target) was on cell (x, y) at `step`.
uint16 id
uint32 step
int32 x
int32 y
