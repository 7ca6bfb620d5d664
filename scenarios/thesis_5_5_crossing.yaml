name: thesis_5_5_crossing
description: >
  Thesis Section 5.5 (Fig. 5.19-5.25): one pedestrian crossing the reference. Reconstructed: the thesis does not give its reference; from the obstacle data it is consistent with a straight line from (0, 0) heading 45 degrees at 0.36 m/s. Robot radius 0.4 m, pedestrian radius 0.3 m and safety distance 0.3 m give d_s = 1 m centre to centre (chosen: the thesis draws d_s = 0.5 m in Fig. 5.25 for this case, and 1 m in Fig. 5.31-5.52).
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
  - {position: [-1.0, 11.0], velocity: [0.3, -0.4], radius: 0.3}
