name: thesis_5_6_fast_crossing
description: >
  Thesis Section 5.6 (Fig. 5.26-5.36): a fast pedestrian, sensed only within 10 m; the thesis's position constraints alone collide near t = 30 s (ours do with avoidance.obstacle_prediction: held, docs/anchor_points.md). Reconstructed: the thesis does not give its reference; from the obstacle data it is consistent with a straight line from (0, 0) heading 45 degrees at 0.36 m/s. Robot radius 0.4 m, pedestrian radius 0.3 m and safety distance 0.3 m give the thesis's d_s = 1 m centre to centre.
duration: 80.0
robot:
  start: [0.0, 0.0, 0.7853981633974483]
  radius: 0.4
  epsilon: 0.2
  a_max: 0.5
controller:
  horizon: 20
  tau: 0.2
  Q: 1.0
  R: 5.0
  S: 9.67
  slack_weight: 1.0e+9
  velocity_constraints: linear
  acceleration_constraints: true
  max_obstacle_constraints: 3
avoidance:
  anchor_points: true
  position_constraints: plain
  safety_distance: 0.3
reference:
  mode: track
  waypoints: [[0.0, 0.0], [15.0, 15.0]]
  speed: 0.36
sensor:
  mode: ground_truth
  range: 10.0
obstacles:
  - {position: [0.0, 30.0], velocity: [0.27, -0.76], radius: 0.3}
