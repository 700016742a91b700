# The main job (python -m wcrl.drive): a scripted driver follows each scenario's reference path
# and writes the top-down trajectory picture and the episode metrics.
defaults:
  - config
  - _self_

drive:
  scenarios: null          # null: every scenario of the world
  policy: scripted         # scripted (path follower) | random
  lookahead: 0.6           # m, path-follower lookahead
  cruise: 0.6              # fraction of v_max on straight path
  turn_done_deg: null      # a turn in place goes on until the heading error is below this (null: until below 50 deg)
  out_dir: .               # relative to the Hydra run directory
task:
  reset_mode: eval
hydra:
  run:
    dir: outputs/drive/${now:%Y-%m-%d_%H-%M-%S}
