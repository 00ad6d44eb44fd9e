# A contact plan, as people send it (topic contact_plan).
# Two forms: if `phases` is non-empty it is used as is (explicit form);
# otherwise the compact form `start` + `steps` is expanded with the default
# durations below by the contact_sequence node.
std_msgs/Header header
# Robot name (config/robots/<robot>.yaml); empty = the node's robot.
string robot
# 0 = the node assigns the next id.
uint32 plan_id 0
ContactPhase[] phases
ContactPatch[] start
Footstep[] steps
# Default durations of the compact form [s].
float64 initial_duration 1.0
float64 swing_duration 0.8
float64 support_duration 0.2
float64 final_duration 1.0
