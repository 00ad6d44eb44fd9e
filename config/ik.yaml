# Second-order whole-body IK (src/wb_ik, paper Sec. VI-A).
#
# One QP per control step over the joint accelerations a [rad/s^2, m/s^2]:
#   min  sum_i weight_i * || J_i a + drift_i - desired_i ||^2 + regularization * ||a||^2
#   s.t. effectors in contact held fixed (equalities), joint position and velocity limits.
# Each tracking task asks desired = reference_acc + kp * error + kd * velocity_error,
# kp in [1/s^2], kd in [1/s]. Weights are dimensionless (the task residuals are accelerations).
qp:
  eps_abs: 1.0e-7            # ProxQP absolute tolerance on the KKT residuals
  max_iter: 100              # outer and inner iterations; feasible steps take far fewer (a cap: see docs/ik.md)
  regularization: 1.0e-6     # keeps the Hessian definite when tasks leave directions free
com:                         # PD on c, dc/dt plus the reference d2c/dt2; soft gains because the
  weight: 10000.0            # feedback is a force the plan does not have (m kp |e|: the base rows'
  kp: 25.0                   # residual with the planned forces, bound 1 % of m g in config/check.yaml)
  kd: 10.0
angular_momentum:            # L_c through the centroidal momentum matrix: dL = A_g,ang a + (dA_g v)_ang
  weight: 10.0               # [1/(N m)^2 relative to the CoM's 1/(m/s^2)^2]: the whole body's L tracks the
                             # plan's within 1 kg m^2/s, with the torques in their limits (limits below)
  kd: 10.0                   # [1/s] on L_ref - L (L is already a velocity)
trunk:                       # base level, facing the mean heading (yaw) of the effectors' targets
  weight: 10.0
  kp: 100.0
  kd: 20.0
posture:                     # joints pulled to the robot's reference posture: resolves redundancy
  weight: 0.1
  kp: 25.0
  kd: 10.0
swing:                       # effectors in flight tracking their spline (PD + feed-forward)
  weight: 10000.0            # above the CoM's: at 1000 fast debris swings landed 5.8-10.6 mm off (0.5-0.8 at 1e4)
  kp: 900.0
  kd: 60.0
contact:                     # effectors in contact: J a + dJ v = -kd J v + kp * error (Baumgarte),
  kp: 2500.0                 # critically damped at 50 rad/s: stiff enough that the integration's
  kd: 100.0                  # O(dt^2) slip stays ~0.01 mm, and stable for dt up to 10 ms
  projection_iterations: 1   # then the joints put the held effectors back on their anchors after each
                             # step: with joints at their velocity limits a 10 ms step slips ~0.2 mm
limits:
  position_margin: 0.005     # [rad] kept from each URDF position limit
  horizon: 0.05              # [s] accelerations must keep q in limits over this horizon too
  velocity_fraction: 1.0     # of the URDF velocity limit
  effort_fraction: 0.9       # of the URDF effort limits: |M a + h - J^T f_ref| per joint, with the plan's forces
swing_yield:                 # the swing weight scaled by (com_error / |CoM error|)^2 above com_error,
  com_error: 0.01            # [m] and back to full from `landing` of the swing to touch-down; without
  landing: 0.7               # it a swing pulled a hard debris plan's CoM 13.8 mm RMS off (7.6 mm with)
swing_shape:
  clearance: 0.05            # [m] apex above the higher of the two footholds
  lift_fraction: 0.4         # of the swing time spent on the lift (and on the landing), in (0, 0.5]
initial_configuration:       # first-order IK that places the first phase's contacts; CoM, trunk
  max_iterations: 200        # and posture weighted by weight * kp above, so that the result is
  contact_tolerance: 1.0e-8  # [m, rad]     an equilibrium of the IK at rest
  com_tolerance: 1.0e-4      # [m] (the posture pulls the equilibrium ~0.01 mm off)
  step_tolerance: 1.0e-9     # [rad, m] converged when no coordinate moves more
  damping: 1.0e-4            # Levenberg-Marquardt weight on ||dq||^2 (plus the current cost)
feasibility:                 # thresholds of the whole-body feasibility report
  com_rms_max: 0.01          # [m]
  contact_drift_max: 0.001   # [m]
  touchdown_error_max: 0.005 # [m] between the planned and the reached placement
  torque_ratio_max: 1.0      # |tau| / effort limit
dynamics:                    # inverse dynamics per step (wb_ik/dynamics.py): contact forces near the
  friction_facets: 8         # plan's in pyramids inscribed in the cones (plan's mu), torques within the
  force_regularization: 1.0e-4  # effort limits, base rows of M a + h = S^T tau + J^T f met
  slack_weight: 1.0e4        # on base-row and torque-limit slacks; >= 1e6 stalled ProxQP (1e3-1e5 iterations)
  tolerance: 0.05            # [N, N m] slacks below it: feasible (base rows then exact to 1e-12 by a
                             # least-norm force correction); above: infeasible, binding limit named
  eps_abs: 1.0e-8
  eps_rel: 1.0e-10
  max_iter: 100              # outer and inner ProxQP iterations
# The Solo-12 URDF in example-robot-data carries placeholder limits (1000 N m, 1000 rad/s);
# the ODRI actuator modules give 2.7 N m peak torque (Grimminger et al., RA-L 2020).
robots:
  solo12:
    effort_limit: 2.7        # [N m], every actuated joint
