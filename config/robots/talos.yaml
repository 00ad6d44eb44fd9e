# TALOS (PAL Robotics), from example-robot-data. Paths are relative to the
# package's robots/ folder. Frames follow REP-103 (x forward, y left, z up).
name: talos
urdf: talos_data/robots/talos_reduced.urdf
srdf: talos_data/srdf/talos.srdf
reference_posture: half_sitting
# Rubber soles on concrete. The inner CWC (alpha = 0.3) leaves far less
# tangential force than mu allows, so a low mu starves the wrench formulation.
default_friction: 0.5
effectors:
  left_sole:
    frame: left_sole_link
    kind: planar
    # sole rectangle in the sole frame [m]: x in [-0.1, 0.1], y in [-0.065, 0.065]
    half_length: 0.10
    half_width: 0.065
  right_sole:
    frame: right_sole_link
    kind: planar
    half_length: 0.10
    half_width: 0.065
  left_gripper:
    frame: gripper_left_joint
    kind: point
  right_gripper:
    frame: gripper_right_joint
    kind: point
# Coarse reachability limits used to reject plans (see contacts.ReachLimits).
reach:
  max_contact_separation: 1.8   # [m] between two simultaneous contacts
  max_step_length: 1.2          # [m] one effector between two placements
  max_phases: 500
