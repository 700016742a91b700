# @package _global_
# Train an assistive (shared-control) model, Sec. 4.5.1: arena world, simulated user, UC-SAC.
#   python -m wcrl.train +experiment=assist user=laggy
#   python -m wcrl.train -m +experiment=assist user=shaky,laggy,twitchy            # Table 4.1
#   python -m wcrl.train +experiment=assist user=laggy algo=sac_agreeability       # Table 4.2 baseline
#   python -m wcrl.train +experiment=assist user=laggy algo.loss.risk_discount=false  # Fig. 4.7 ablation
#   python -m wcrl.train +experiment=assist user=laggy randomization=sim2real      # Sec. 4.6.2 (real chair)
defaults:
  - override /task: shared_control
  - override /world: arena
  - override /algo: uc_sac
  - _self_

train:
  total_steps: 300000
hydra:
  run:
    dir: outputs/train/assist_${algo.name}_${oc.select:user.name,user}/${now:%Y-%m-%d_%H-%M-%S}_seed${seed}
