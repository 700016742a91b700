# SAC with automatic temperature (Sec. 3.4.2), Table 3.3 hyperparameters.
name: sac
builder: wcrl.algos.build_sac
model:
  hidden: [256, 256]
  activation: relu
loss:
  _target_: wcrl.losses.fast_sac.FastSACLoss   # = torchrl.objectives.SACLoss math, ~1.75x faster (tests/test_fast_sac.py); torchrl.objectives.SACLoss works too
  _partial_: true
  num_qvalue_nets: 2
  loss_function: l2
  alpha_init: 1.0
  target_entropy: auto
gamma: 0.99
tau: 0.005
lr: 3.0e-4          # one value, or per loss parameter group: {actor_network_params: .., qvalue_network_params: .., log_alpha: ..}
