# @package _global_
# The generalist recipe (issue 16): SAC on a mix of procedural buildings (wcrl/sim/generator.py,
# conf/world/procedural.yaml) and the WST training track, each chair in its own world, redrawn every
# 20 episodes. The track stays the main evaluation world (Sc.1 and Sc.2 from their starts); the
# procedural buildings are evaluated on their own episodes; best.pt maximises the mean success over
# both (training worlds only: wst_unseen is never used to choose anything).
#   python -m wcrl.train +experiment=generalist [seed=0]
#   python -m wcrl.train -m +experiment=generalist seed=0,1,2
train:
  worlds: {procedural: 0.7, wst_train: 0.3}
  best_metric: [success_worlds, return]
hydra:
  run:
    dir: outputs/train/generalist_${algo.name}/${now:%Y-%m-%d_%H-%M-%S}_seed${seed}
