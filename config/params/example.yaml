# ROS 2 parameters of the lpg and ik nodes (the table in docs/ros_pipeline.md):
#   python -m centroidal_lpg.nodes.lpg_node --ros-args --params-file config/params/example.yaml
#   python -m centroidal_lpg.nodes.ik_node --ros-args --params-file config/params/example.yaml
# `/**/lpg` matches the node in any namespace. Write floats with a decimal point: an integer
# (50) for a float parameter is refused as the wrong type, and the node does not start.
# A flag on the command line (--rate 20) overrides the file.
/**/lpg:
  ros__parameters:
    rate: 50.0                      # [Hz]
    horizon: 1.5                    # [s]
    control: wrench                 # forces | wrench
    ocp:                            # OcpSettings weights (defaults: config/ocp.yaml)
      weight_angular_momentum: 10.0 # Table II's (DebrisConfig)
/**/ik:
  ros__parameters:
    rate: 50.0                      # [Hz], the lpg's
    max_step: 0.005                 # [s]
    ik:                             # IkSettings gains (defaults: config/ik.yaml)
      com:
        kp: 400.0                   # [1/s^2]
        kd: 40.0                    # [1/s]
      swing:
        weight: 10000.0
