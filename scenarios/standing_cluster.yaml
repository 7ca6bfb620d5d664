name: standing_cluster
description: >
  Not in the thesis: the goal lies behind three people standing across the path with no
  gap the wheelchair fits through (0.36-0.62 m between their bodies), the path slanted
  at 21.8 degrees and offset from the origin. The MPC alone waits in front of them for
  good; with reference.replan the global layer plans round them once they have stood
  for a second, and the path is followed by progress (docs/planning.md).
duration: 80.0
robot:
  start: [1.0, 2.0, 0.3805]
  radius: 0.4
controller:
  horizon: 20
  tau: 0.2
avoidance:
  anchor_points: false
  position_constraints: plain
reference:
  mode: progress
  waypoints: [[1.0, 2.0], [11.0, 6.0]]
  speed: 0.36
  goal_tolerance: 0.25
  replan: {planner: grid_astar, inflation: 0.5, resolution: 0.1}
obstacles:
  - {position: [6.705, 3.356], velocity: [0.0, 0.0], radius: 0.3}
  - {position: [6.699, 4.312], velocity: [0.0, 0.0], radius: 0.3}
  - {position: [6.097, 5.008], velocity: [0.0, 0.0], radius: 0.3}
