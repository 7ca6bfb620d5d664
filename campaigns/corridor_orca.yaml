# Family corridor with ORCA pedestrians who see the robot and react to it, walking both
# ways between walls 3 m apart (mpc_casadi/campaign/families.py); with and without the
# global layer's replanning (docs/planning.md). ORCA pads every agent's radius by 0.01 m,
# as CrowdNav's ORCA does (pedestrians.orca.safety_space, docs/pedestrians.md): without
# it ORCA's people pass at exactly contact, and brush a wheelchair that stands or backs
# away by 3-10 mm (docs/campaigns.md).
name: corridor_orca
family: corridor
episodes: 100
seed: 2000
settings: {size: 6.0, width: 3.0, speed: [0.6, 1.2], time_limit: 60.0, model: orca,
           robot_visible: true}
scenario: {pedestrians: {orca: {safety_space: 0.01}}}
variants:
  anchor_plain: {avoidance: {anchor_points: true, position_constraints: plain}}
  plain: {avoidance: {anchor_points: false, position_constraints: plain}}
  social: {avoidance: {anchor_points: false, position_constraints: social}}
  # the global layer: replanned round walls and people who stand (docs/planning.md)
  anchor_plain_replan: {avoidance: {anchor_points: true, position_constraints: plain}, reference: {replan: {}}}
  plain_replan: {avoidance: {anchor_points: false, position_constraints: plain}, reference: {replan: {}}}
  social_replan: {avoidance: {anchor_points: false, position_constraints: social}, reference: {replan: {}}}
