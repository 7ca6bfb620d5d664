# Family standing with constant-velocity pedestrians (mpc_casadi/campaign/families.py).
name: standing
family: standing
episodes: 100
seed: 2000
settings: {size: 5.0, humans: 4, speed: [0.0, 0.0], time_limit: 60.0}
variants:
  anchor_plain: {avoidance: {anchor_points: true, position_constraints: plain}}
  plain: {avoidance: {anchor_points: false, position_constraints: plain}}
  social: {avoidance: {anchor_points: false, position_constraints: social}}
  # the global layer: replanned round walls and people who stand (docs/planning.md)
  anchor_plain_replan: {avoidance: {anchor_points: true, position_constraints: plain}, reference: {replan: {}}}
  plain_replan: {avoidance: {anchor_points: false, position_constraints: plain}, reference: {replan: {}}}
  social_replan: {avoidance: {anchor_points: false, position_constraints: social}, reference: {replan: {}}}
