# One convex planar contact surface of a Terrain (docs/contact_planning.md).
# vertices: the polygon in order (either winding), in the Terrain's frame [m];
# all on one plane (within 1 mm), convex, 3 to 32 of them. Its normal points
# out of the environment: up, unless the surface is vertical (then by the
# right-hand rule of the vertex order).
string name
geometry_msgs/Point[] vertices
# Coulomb friction coefficient [-]; 0 = the robot's default.
float64 friction 0.0
# Effectors that may make contact here (config/robots/<robot>.yaml); empty = every one.
string[] effectors
