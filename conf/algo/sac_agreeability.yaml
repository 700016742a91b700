# "Original SAC" baseline (Table 4.2): SAC (conf/algo/sac.yaml) with the agreeability reward
# psi = exp(-k ||a_h - a||) (Eq. 4.15) added to the reward (wcrl.envs.agreeability). Shared control only.
name: sac_agreeability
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
env_transforms:     # appended by wcrl.train.make_train_env to the training and the evaluation env
  - _target_: wcrl.envs.agreeability.AgreeabilityReward
    k: 1.0          # sharpness per normalised action unit
    weight: 1.0     # scale of the bonus added to the reward
