# Centroidal state at header.stamp, world frame, SI units.
std_msgs/Header header
uint32 plan_id
# Time since the plan's start as the lpg runs it [s] (0 outside a plan): equal to
# header.stamp minus the ContactSequence stamp, unless the lpg resumed the plan
# after an outage where the robot had stopped (it then runs that much later).
float64 plan_time
# CoM position c [m], velocity [m/s], acceleration [m/s^2].
geometry_msgs/Point com
geometry_msgs/Vector3 com_velocity
geometry_msgs/Vector3 com_acceleration
# Angular momentum about the CoM L_c [kg m^2/s] and its rate [N m].
geometry_msgs/Vector3 angular_momentum
geometry_msgs/Vector3 angular_momentum_rate
ContactForce[] contacts
