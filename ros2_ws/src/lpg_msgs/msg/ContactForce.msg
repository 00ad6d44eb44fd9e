# The forces of one effector in contact, world frame.
string effector
ContactPointForce[] points
# Resultant force [N] and torque [N m] about the effector's contact frame origin, world axes.
geometry_msgs/Wrench wrench
