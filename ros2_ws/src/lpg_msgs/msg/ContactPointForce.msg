# A force applied by the environment at one contact point, world frame.
geometry_msgs/Point position
# [N]
geometry_msgs/Vector3 force
