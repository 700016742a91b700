# Autonomous navigation (Sec. 3.4.1): reward Eq. 3.18-3.21 with Table 3.1 and the errata of
# wcrl/tasks/rewards.py; terminal states of wcrl/tasks/navigation.py.
task:
  reset_mode: train
  scenario: null
  crash_range: 0.05
  overturn_deg: 30.0
  stuck_steps: 100
  stuck_distance: 0.05
  stuck_yaw: 0.1
  max_steps: null
  pose_source: odometry
  start_lateral_jitter: 0.15
  start_yaw_jitter_deg: 30.0
  start_goal_clearance: 1.0
  start_before_previous: 0.0     # m: starts for subgoal k may lie this far before subgoal k-1 (inside its goal circle)
  arena_clearance: 0.9
  eval_start_jitter: 0.0
  eval_yaw_jitter_deg: 0.0
  train_scenario_weights: null   # {scenario: weight} for training resets; null: uniform
  train_subgoal_weights: null    # {scenario: [weight per subgoal]}: which subgoal a training start precedes; null: uniform
  train_scenario_start_p: 0.0    # probability that a training episode starts at its scenario's start (as evaluation does)
  handover_start_p: 0.0          # probability that a start for subgoal k > 0 is a pooled pose where this env reached k-1
  handover_pool_size: 256        # hand-over poses kept per scenario and subgoal (in memory)
  turn_start_p: 0.0              # probability that a start is mid-turn at a turn in place of the path (heading along the turn)
  turn_start_min_deg: 100.0      # what counts as a turn in place: the path turns this much within 0.25 m
  turn_start_jitter: 0.05        # m: turn starts move by up to this (x and y)
reward:
  mode: autonomous
  l_d: 5.0
  l_s: 1.0
  l_g: 1.0
  alpha: -0.25
  d_min: 0.1
  d_min_window: 20
  beta1: -0.25
  beta2: -0.125
  s_min: 0.25
  goal_reward: 100.0
  time_penalty: -0.1
  crash_reward: -100.0
