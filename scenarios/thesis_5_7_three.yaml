name: thesis_5_7_three
description: >
  Thesis Section 5.7 (Fig. 5.37-5.44, Eq. 5.14): three pedestrians, one avoidance merged into another. Reconstructed: the thesis does not give its reference; from the obstacle data it is consistent with a straight line from (0, 0) heading 45 degrees at 0.36 m/s. Robot radius 0.4 m, pedestrian radius 0.3 m and safety distance 0.3 m give the thesis's d_s = 1 m centre to centre.
  With the reference starting at (0, 0) no pedestrian of Eq. 5.14 comes near the robot in time (every method gives the same run), while the thesis shows three avoidances. The thesis does not say when in the run the pedestrians are at the listed positions: here the robot and its reference start 2.2 m behind (0, 0) on the same 45-degree line, at the same speed, so that without avoidance pedestrians 1 and 2 collide with the robot, and the avoidance of pedestrian 3 merges into that of pedestrian 2 (Fig. 5.41-5.42).
duration: 100.0
robot:
  start: [-1.5556, -1.5556, 0.7853981633974483]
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
  waypoints: [[-1.5556, -1.5556], [15.0, 15.0]]
  speed: 0.36
sensor:
  mode: ground_truth
  range: 10.0
obstacles:
  - {position: [-1.0, 9.0], velocity: [0.2, -0.6], radius: 0.3}
  - {position: [25.0, 0.0], velocity: [-0.6, 0.2], radius: 0.3}
  - {position: [20.0, -10.0], velocity: [-0.3, 0.4], radius: 0.3}
