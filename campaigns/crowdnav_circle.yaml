# CrowdNav's circle crossing (Chen et al. 2019): circle of radius 4 m, 5 humans of radius
# 0.3 m at 1 m/s, ORCA, the robot invisible to them, 500 episodes, seeds 1000 + i.
# Success and collision as CrowdNav defines them (docs/metrics.md). CrowdNav's robot
# walks at 1 m/s and gets 25 s; the wheelchair's v_max is 0.55 m/s, so the episode's own
# limit is 25 s scaled to its reference speed (25 * 1.0 / 0.45 = 55.6 s), and success
# within CrowdNav's 25 s is reported beside it. CrowdNav counts the goal reached when the
# robot is within its radius of it: goal_tolerance is the robot's radius here too.
name: crowdnav_circle
family: circle_crossing
episodes: 500
seed: 1000
settings:
  humans: 5
  speed: [1.0, 1.0]
  radius: [0.3, 0.3]
  size: 4.0
  robot_speed: 0.45
  time_limit: 55.6
  model: orca
  robot_visible: false
also_time_limits: [25.0]
scenario: {reference: {goal_tolerance: 0.4}}
variants:
  anchor_plain: {avoidance: {anchor_points: true, position_constraints: plain}}
  anchor_social: {avoidance: {anchor_points: true, position_constraints: social}}
  plain: {avoidance: {anchor_points: false, position_constraints: plain}}
  social: {avoidance: {anchor_points: false, position_constraints: social}}
  none: {avoidance: {anchor_points: false, position_constraints: none}}
