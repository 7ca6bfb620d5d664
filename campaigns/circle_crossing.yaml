# Circle crossing (CrowdNav's family) with constant-velocity pedestrians, 5 humans.
name: circle_crossing
family: circle_crossing
episodes: 100
seed: 1000
settings: {humans: 5, speed: [1.0, 1.0], radius: [0.3, 0.3], size: 4.0, time_limit: 60.0}
variants:
  anchor_plain: {avoidance: {anchor_points: true, position_constraints: plain}}
  anchor_social: {avoidance: {anchor_points: true, position_constraints: social}}
  plain: {avoidance: {anchor_points: false, position_constraints: plain}}
  social: {avoidance: {anchor_points: false, position_constraints: social}}
  anchor_only: {avoidance: {anchor_points: true, position_constraints: none}}
  none: {avoidance: {anchor_points: false, position_constraints: none}}
