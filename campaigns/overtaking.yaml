# Family overtaking with constant-velocity pedestrians (mpc_casadi/campaign/families.py).
name: overtaking
family: overtaking
episodes: 100
seed: 2000
settings: {size: 4.0, humans: 2, speed: [0.1, 0.3], time_limit: 60.0}
variants:
  anchor_plain: {avoidance: {anchor_points: true, position_constraints: plain}}
  plain: {avoidance: {anchor_points: false, position_constraints: plain}}
  social: {avoidance: {anchor_points: false, position_constraints: social}}
