# One effector in contact with the environment.
# placement: pose of the effector's contact frame in the world frame (REP-103);
# its z axis is the contact normal, pointing out of the environment [m].
uint8 TYPE_ROBOT_DEFAULT=0
uint8 TYPE_PLANAR=1
uint8 TYPE_POINT=2
string effector
geometry_msgs/Pose placement
# Coulomb friction coefficient [-]; 0 means the robot's default.
float64 friction_coefficient 0.0
# TYPE_*; TYPE_ROBOT_DEFAULT takes the effector's kind from config/robots/<robot>.yaml.
uint8 contact_type 0
