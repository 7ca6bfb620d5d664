name: thesis_5_3_wall
description: >
  Thesis Section 5.3-5.4 (Fig. 5.1-5.18): goal regulation past a wall at y = -1.5 with two
  goals, N = 15, S = 43 I (Eq. 5.3). Reconstructed: the thesis does not give the start or the
  goals; the first goal is placed where the wall's margin binds (P must stay
  radius + epsilon + safety_distance = 0.9 m above the wall), the second beyond it.
duration: 60.0
robot:
  start: [0.0, 0.0, 0.0]
  radius: 0.4
  wheel_radius: 0.36
  wheel_distance: 0.65
  epsilon: 0.2
  v_max: 0.55
  v_min: -0.55
  a_max: 0.5
controller:
  horizon: 15
  tau: 0.2
  Q: 1.0
  R: 5.0
  S: 43.0
  slack_weight: 1.0e+9
  velocity_constraints: linear
  acceleration_constraints: true
  max_obstacle_constraints: 3
  solver: daqp
avoidance:
  position_constraints: plain
  safety_distance: 0.3
reference:
  mode: goals
  waypoints: [[4.0, -0.6], [8.0, 0.5]]
  goal_tolerance: 0.1
sensor:
  mode: ground_truth
  range: 10.0
map:
  segments: [[[-2.0, -1.5], [12.0, -1.5]]]
