name: flat_walk
description: TALOS walks 0.6 m forward on flat ground, six steps of 0.15-0.3 m, rest to rest.
robot: talos
initial_duration: 0.6
final_duration: 0.8
swing_duration: 0.8
support_duration: 0.25
start:
  left_sole: {xyz: [0.0, 0.085, 0.0]}
  right_sole: {xyz: [0.0, -0.085, 0.0]}
steps:
  - {effector: right_sole, xyz: [0.15, -0.085, 0.0]}
  - {effector: left_sole, xyz: [0.30, 0.085, 0.0]}
  - {effector: right_sole, xyz: [0.45, -0.085, 0.0]}
  - {effector: left_sole, xyz: [0.60, 0.085, 0.0]}
  - {effector: right_sole, xyz: [0.60, -0.085, 0.0]}
terrain:
  - {xyz: [0.3, 0.0, -0.025], size: [1.4, 1.0, 0.05]}
