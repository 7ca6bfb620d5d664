name: thesis_5_7_opposite
description: >
  Thesis Section 5.7 (Fig. 5.45-5.52, Eq. 5.15): two pedestrians from opposite sides. Reconstructed: the thesis does not give its reference; from the obstacle data it is consistent with a straight line from (0, 0) heading 45 degrees at 0.36 m/s. Robot radius 0.4 m, pedestrian radius 0.3 m and safety distance 0.3 m give the thesis's d_s = 1 m centre to centre.
  With the reference starting at (0, 0) neither pedestrian of Eq. 5.15 comes near the robot in time, while the thesis shows two avoidances. The thesis does not say when in the run the pedestrians are at the listed positions: here the robot and its reference start 2.5 m ahead of (0, 0) on the same 45-degree line, at the same speed, so that without avoidance pedestrian 2 collides and pedestrian 1 passes within the safety distance.
duration: 100.0
robot:
  start: [1.7678, 1.7678, 0.7853981633974483]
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
  waypoints: [[1.7678, 1.7678], [15.0, 15.0]]
  speed: 0.36
sensor:
  mode: ground_truth
  range: 10.0
obstacles:
  - {position: [2.0, 20.0], velocity: [0.3, -0.8], radius: 0.3}
  - {position: [25.0, 0.0], velocity: [-0.6, 0.3], radius: 0.3}
