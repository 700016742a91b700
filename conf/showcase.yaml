# The showcase, the README's main command: python -m wcrl.showcase [user=laggy] [episodes=5]
# A shipped shared-control model vs. the user alone on the combined WST scenario (wcrl/showcase.py).
defaults:
  - evaluate_shared
  - _self_

assist: policies/uc_sac_laggy_imminent/policy.pt   # UC-SAC with the imminent risk (+assist_variant=imminent), trained with the laggy user on the 4.65M generalist in the procedural buildings (seed 0 of 3, the best in-training return: docs/results/chapter4.md); any checkpoint path
user: laggy                               # the simulated user: optimal | shaky | laggy | twitchy
episodes: 5
hydra:
  run:
    dir: outputs/showcase/${now:%Y-%m-%d_%H-%M-%S}
