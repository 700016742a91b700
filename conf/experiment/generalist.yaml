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
# standing still for task.stuck_steps costs what a crash costs (-50 elsewhere): in the generated buildings the
# stall rule ended 26 of 60 episodes of the 4.2M generalist, and every wst_unseen path2 episode of the shipped
# one (docs/decisions.md "Stuck ends the episode"); from 4.325M of seed 0's run (2026-12-23)
task:
  reward:
    stuck_reward: -100.0
hydra:
  run:
    dir: outputs/train/generalist_${algo.name}/${now:%Y-%m-%d_%H-%M-%S}_seed${seed}
