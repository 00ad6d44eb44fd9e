# A validated, timed contact sequence (topic contact_sequence).
# header.stamp: time at which the first phase starts; header.frame_id: world frame.
std_msgs/Header header
uint32 plan_id
string robot
ContactPhase[] phases
