# SAC as in sac.yaml but with TorchRL's own SACLoss (the reference that wcrl's FastSACLoss is
# tested against, tests/test_fast_sac.py): python -m wcrl.train algo=sac_torchrl
defaults:
  - sac
  - _self_
name: sac_torchrl
loss:
  _target_: torchrl.objectives.SACLoss
