name: laser_corridor
description: >
  Not from the thesis: a 3 m wide corridor (walls at y = -1.5 and y = 1.5) with two
  pedestrians walking towards the robot and one overtaking it, seen only by the simulated
  laser (2 cm noise, 2 % dropouts): walls become perceived line constraints, pedestrians
  tracks (docs/perception.md). The reference runs along the corridor's centre line.
  Plain position constraints: with `social` the tangent at the relative velocity's contact
  point and the walls leave no room in a 3 m corridor (solver failures, collisions).
duration: 60.0
robot:
  start: [0.0, 0.0, 0.0]
  radius: 0.4
  epsilon: 0.2
  a_max: 0.5
controller:
  horizon: 20
  tau: 0.2
  max_obstacle_constraints: 4
avoidance:
  position_constraints: plain
  safety_distance: 0.2
reference:
  mode: track
  waypoints: [[0.0, 0.0], [16.0, 0.0]]
  speed: 0.36
obstacles:
  - {position: [9.0, 0.6], velocity: [-0.7, 0.0], radius: 0.3}
  - {position: [14.0, -0.6], velocity: [-0.9, 0.0], radius: 0.3}
  - {position: [-4.0, 0.8], velocity: [0.7, 0.0], radius: 0.3}
sensor:
  mode: laser
  range: 10.0
  resolution_deg: 0.33
  noise_std: 0.02
  dropout: 0.02
map:
  segments:
    - [[-6.0, -1.5], [20.0, -1.5]]
    - [[-6.0, 1.5], [20.0, 1.5]]
