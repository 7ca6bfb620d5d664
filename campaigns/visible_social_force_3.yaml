# Circle crossing with 3 pedestrians (social_force) who see the robot and react to it.
name: visible_social_force_3
family: circle_crossing
episodes: 200
seed: 3000
settings: {humans: 3, speed: [1.0, 1.0], radius: [0.3, 0.3], size: 4.0, robot_speed: 0.45,
           time_limit: 55.6, model: social_force, robot_visible: true}
variants:
  anchor_plain: {avoidance: {anchor_points: true, position_constraints: plain}}
  plain: {avoidance: {anchor_points: false, position_constraints: plain}}
  social: {avoidance: {anchor_points: false, position_constraints: social}}
