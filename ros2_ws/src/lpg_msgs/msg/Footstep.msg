# One step of the compact footstep form of ContactPlan: the effector breaks
# contact (swing phase), then makes contact at `placement` (support phase).
string effector
geometry_msgs/Pose placement
# true: break the contact for good (placement is ignored).
bool release false
# Coulomb friction coefficient at the new placement [-]; 0 = robot default.
float64 friction_coefficient 0.0
# Durations [s]; 0 = the plan's default.
float64 swing_duration 0.0
float64 support_duration 0.0
