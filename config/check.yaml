# Bounds of `python -m centroidal_lpg.bag check <bag>` (src/centroidal_lpg/bag/check.py).
# A check fails when its worst value exceeds its bound. Units in brackets; "m g" is the
# robot's weight from its URDF (Pinocchio's total mass times |gravity|).
# Write floats with a dot and a signed exponent (1.0e-6): YAML 1.1 reads 1e-6 as a string.

# Newton-Euler of every centroidal state (centroidal_reference and every horizon knot)
newton_euler_linear: 1.0e-6        # [m g]        |m (c'' - g) - sum f|
newton_euler_angular: 1.0e-6       # [m g * 1 m]  |dL/dt - sum (p - c) x f|
# Horizon knot k+1 against knot k integrated over dt with the knots' accelerations (the OCP's
# scheme: affine wrench between knots); the OCP's constraint tolerance, in its own units
integration_com: 1.0e-4            # [m]
integration_com_velocity: 1.0e-4   # [m/s]
integration_angular_momentum: 1.0e-4  # [m^2/s], times the robot mass -> [kg m^2/s]
# Contacts
friction_margin: 0.1               # [-]  |f_t| / (mu f_n) <= 1 - margin at every contact point;
                                   #      the margin config/ocp.yaml plans with (tests/test_bag_check.py)
cop_outside_patch: 1.0e-6          # [m]  distance of a patch's CoP outside its sole rectangle
contact_position: 1.0e-6           # [m]  distance of a published contact point from its plan patch
swing_force: 1.0e-6                # [m g] |force| of an effector the plan has not in contact
# Whole body (Pinocchio on joint_states + ik/base_pose) against centroidal_reference
ik_com: 1.0e-2                     # [m]
ik_angular_momentum_relative: 0.1  # [-] of max |L_ref| over the bag ...
ik_angular_momentum_absolute: 1.0  # [kg m^2/s] ... or this, whichever is larger
whole_body: 1.0e-2                 # [m g] force rows, [m g * 1 m] torque rows (about the CoM)
# Joints, against the URDF's limits
joint_position: 0.0                # [rad or m] beyond [lower, upper]
joint_velocity: 1.0                # [-] |v| / velocity limit
joint_effort: 1.0                  # [-] |tau| / effort limit
# Stamps: header.stamp of each topic (and the knots of each horizon) never go back
stamp_backwards: 0.0               # [s]
