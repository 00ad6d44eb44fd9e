# Centroidal state at header.stamp, world frame, SI units.
std_msgs/Header header
uint32 plan_id
# CoM position c [m], velocity [m/s], acceleration [m/s^2].
geometry_msgs/Point com
geometry_msgs/Vector3 com_velocity
geometry_msgs/Vector3 com_acceleration
# Angular momentum about the CoM L_c [kg m^2/s] and its rate [N m].
geometry_msgs/Vector3 angular_momentum
geometry_msgs/Vector3 angular_momentum_rate
ContactForce[] contacts
