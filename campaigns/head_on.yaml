# Family head_on with constant-velocity pedestrians (mpc_casadi/campaign/families.py).
name: head_on
family: head_on
episodes: 100
seed: 2000
settings: {size: 5.0, humans: 3, speed: [0.6, 1.2], time_limit: 60.0}
variants:
  anchor_plain: {avoidance: {anchor_points: true, position_constraints: plain}}
  plain: {avoidance: {anchor_points: false, position_constraints: plain}}
  social: {avoidance: {anchor_points: false, position_constraints: social}}
