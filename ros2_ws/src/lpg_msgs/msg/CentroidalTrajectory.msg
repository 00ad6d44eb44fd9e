# The LPG's horizon (topic centroidal_trajectory): knots stamped with their
# absolute times, first knot = the state the solve started from.
std_msgs/Header header
uint32 plan_id
CentroidalState[] knots
