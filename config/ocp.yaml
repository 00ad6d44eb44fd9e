# Centroidal OCP (src/centroidal_lpg/ocp, paper eq. 20): the settings the lpg node, `make demo`
# and the benchmarks read through OcpSettings.from_yaml(). Every key is an OcpSettings field
# (its docstring explains each one); the dataclass defaults equal this file
# (tests/test_ocp.py). The Table II (debris) runs set their own weights: DebrisConfig.
# Write floats with a dot and a signed exponent (1.0e+4): YAML 1.1 reads 1e4 and 1.0e4 as strings.
control: wrench                  # the 6D centroidal wrench in the quadratic CWC; `forces`: point forces
wrench_cone: quadratic           # `linear`: the double-description LWC (Table II)
linear_cone_rows: 160            # facet rows per phase reserved for `linear`
cwc_alpha: 0.3                   # inner scaling of the quadratic CWC, or `tuned` (per phase)
cone_smoothing: 1.0e-2           # epsilon of the smooth cones [weight units]
# cost weights (>= 0); the robot's weight m g is the unit of forces
weight_com_acceleration: 10.0    # ||ddc||^2
weight_angular_momentum_rate: 10.0  # ||dL/m||^2
weight_angular_momentum: 1000.0  # ||L/m||^2 (Table II: 10): a plan whose L the whole body can produce
                                 # (sustained L is not: the arms reach their limits; docs/ik.md)
weight_proxy: 1.0                # -sum log p(c) (Table II: 10; at 10 the flat walk's receding
                                 # horizon squats to a 0.64 m CoM: OcpSettings.weight_proxy)
weight_force_regularization: 1.0e-2  # sum ||f||^2 (forces only)
weight_control_rate: 1.0e-3      # ||du/dt||^2
weight_rest: 1.0e+4              # at rest after the sequence (eq. 20e)
proxy_mode: product              # eq. 12; `min`
proxy_nodes: midpoint            # `gauss`: on the Gauss-Legendre nodes
# transcription
intervals_per_second: 10.0
min_intervals_per_phase: 2
quadrature_nodes: 3
duration_bounds: null            # [low, high] x nominal: phase durations optimised (offline only)
keep_total_duration: false
landing_ramp_s: 0.1              # a landing contact's force ramps in from 0 over this time [s]
# plans a robot can follow (docs/ocp.md)
friction_margin: 0.1             # every cone uses mu_eff = (1 - margin) mu of the plan's mu
max_body_rate: 0.3               # omega_max [rad/s]: ||L|| <= lambda_max(I_G) omega_max; null: no bound
rest_centred: true               # the rest penalty also centres the CoM over the final feet
# solver
solver: fatrop                   # `ipopt`
max_iterations: 200
tolerance: 1.0e-4
barrier_init: null               # null: OcpSettings.initial_barrier (3e-3 forces/fatrop, else 1e-3)
barrier_init_warm: null          # null: OcpSettings.warm_barrier (1e-3 forces/fatrop, else 1e-5)
solver_warm: null                # warm-started solves (receding horizon); null: ipopt for forces, else `solver`
compiled: false                  # C-compiled NLP functions (the nodes' `compiled` parameter)
