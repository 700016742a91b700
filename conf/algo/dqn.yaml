# Dueling double DQN, the discrete ablation of Sec. 3.4.2 (docs/thesis_notes.md section 3): 15 actions =
# 3 linear values evenly in [0, v_max] x 5 angular values evenly in [-w_max, w_max]
# (wcrl.envs.DiscreteActions, applied to the training and the evaluation env).
name: dqn
builder: wcrl.algos.build_dqn
env_transforms:
  - _target_: wcrl.envs.DiscreteActions
    n_linear: 3
    n_angular: 5
    linear_range: [0.0, 1.0]     # of v_max: stop, half, full speed (no reversing)
    angular_range: [-1.0, 1.0]   # of w_max
model:
  hidden: [256, 256]   # shared trunk (DuelingMlpDQNet features)
  head_hidden: [256]   # hidden layers of the value and the advantage stream each
  activation: relu
loss:
  _target_: torchrl.objectives.DQNLoss
  _partial_: true
  double_dqn: true
  delay_value: true
  loss_function: l2
exploration:          # EGreedyModule, epsilon annealed linearly over env steps
  eps_init: 1.0
  eps_end: 0.05
  annealing_steps: 250000
gamma: 0.99
lr: 3.0e-4           # one value, or {value_network_params: ..}
target_update:       # called with the loss; or torchrl.objectives.HardUpdate with value_network_update_interval
  _target_: torchrl.objectives.SoftUpdate
  _partial_: true
  tau: 0.005
