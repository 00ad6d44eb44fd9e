# Exp. 2's stairs (6 x 10 cm x 30 cm, config/scenarios/exp2_stairs.yaml) as contact surfaces only,
# a goal on the top and Exp. 2's phase durations: python -m contact_planner config/terrains/exp2_stairs.yaml
robot: talos
goal: {xy: [1.8, 0.0], yaw: 0.0}
initial_duration: 2.0
swing_duration: 1.4
support_duration: 0.2
final_duration: 3.0
start:
  left_sole: {xyz: [0.0, 0.085, 0.0]}
  right_sole: {xyz: [0.0, -0.085, 0.0]}
surfaces:
  - {name: ground, vertices: [[0.15, 0.4, 0], [-0.35, 0.4, 0], [-0.35, -0.4, 0], [0.15, -0.4, 0]]}
  - {name: stair_1, vertices: [[0.45, 0.4, 0.1], [0.15, 0.4, 0.1], [0.15, -0.4, 0.1], [0.45, -0.4, 0.1]]}
  - {name: stair_2, vertices: [[0.75, 0.4, 0.2], [0.45, 0.4, 0.2], [0.45, -0.4, 0.2], [0.75, -0.4, 0.2]]}
  - {name: stair_3, vertices: [[1.05, 0.4, 0.3], [0.75, 0.4, 0.3], [0.75, -0.4, 0.3], [1.05, -0.4, 0.3]]}
  - {name: stair_4, vertices: [[1.35, 0.4, 0.4], [1.05, 0.4, 0.4], [1.05, -0.4, 0.4], [1.35, -0.4, 0.4]]}
  - {name: stair_5, vertices: [[1.65, 0.4, 0.5], [1.35, 0.4, 0.5], [1.35, -0.4, 0.5], [1.65, -0.4, 0.5]]}
  - {name: stair_6, vertices: [[2.35, 0.4, 0.6], [1.65, 0.4, 0.6], [1.65, -0.4, 0.6], [2.35, -0.4, 0.6]]}
