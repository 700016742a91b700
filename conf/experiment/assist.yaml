# @package _global_
# Train an assistive (shared-control) model, Sec. 4.5.1: simulated user, UC-SAC, in the Chapter 3
# generator's corridor networks (world=procedural with the keys below: 1-1.5 m corridors between 2 m
# junctions, side rooms behind 0.9-1.0 m doors, ramps; 3 chained goals the user drives to), not the
# thesis's open arena, whose obstacles stay >= 1.3 m apart so that no training state looks like the
# test track's doors and 1 m corridors (docs/decisions.md, "Where the assistive agents train" and
# "Corridor networks for the assistive agents"; docs/results/ch4/corridors/).
#   python -m wcrl.train +experiment=assist user=laggy
#   python -m wcrl.train +experiment=assist user=laggy world=arena                # the thesis's arena (Fig. 4.2)
#   python -m wcrl.train -m +experiment=assist user=shaky,laggy,twitchy            # Table 4.1
#   python -m wcrl.train +experiment=assist user=laggy algo=sac_agreeability       # Table 4.2 baseline
#   python -m wcrl.train +experiment=assist user=laggy algo.loss.risk_discount=false  # Fig. 4.7 ablation
#   python -m wcrl.train +experiment=assist user=laggy randomization=sim2real      # Sec. 4.6.2 (real chair)
defaults:
  - override /task: shared_control
  - override /world: procedural
  - override /algo: uc_sac
  - _self_

train:
  total_steps: 500000   # issue 17: until the learning curve flattens (docs/results/chapter4.md)
  keep_every: 50000     # checkpoints/step_<N>.pt: the curve's plateau is judged on them
hydra:
  run:
    dir: outputs/train/assist_${algo.name}_${oc.select:user.name,user}/${now:%Y-%m-%d_%H-%M-%S}_seed${seed}
world:
  generator:            # corridor networks (docs/decisions.md "Corridor networks for the assistive agents"): the
    room_p: 0.0         #   user alone spends 53-54 % of its steps in passages under 1.55 m there, against 8-12 % in
    hall_p: 0.0         #   the default buildings and 89-95 % on the track (docs/results/ch4/corridors/); side rooms
    cell_size: 7.0      #   keep the 0.9-1.0 m doors in side walls, ramps the straight stretches
    junction_min: 2.0   # m: the junction squares are where episodes start (the turn in place fits)
    corridor_width: [1.0, 1.5]   # the track's 1-1.5 m corridors (issue 17)
    door_width: [0.9, 1.0]
    stub_p: 0.0
    open_hall_p: 0.0   # no 2 x 2-cell open halls (docs/decisions.md "Open space past the sonars' range"): the
                       # assistive agent needs its data in doors and narrow corridors (docs/results/ch4/risk_scale.md),
                       # and the WST-trained user circled in halls; the Chapter 3 generalist ignores this key
