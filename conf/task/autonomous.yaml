# Autonomous navigation (Sec. 3.4.1): reward Eq. 3.18-3.21 with Table 3.1 and the errata of
# wcrl/tasks/rewards.py; terminal states of wcrl/tasks/navigation.py.
# TaskConfig fields (wcrl/tasks/navigation.py) at the top of the group: task.crash_range, ...
reset_mode: train
scenario: null
crash_range: 0.05
overturn_deg: 30.0
stuck_steps: 100
stuck_distance: 0.05
stuck_yaw: 0.1
stuck_terminates: true       # stuck (no motion for stuck_steps) ends the episode with reward.stuck_reward
max_steps: null
pose_source: odometry
start_lateral_jitter: 0.15
start_yaw_jitter_deg: 30.0
start_goal_clearance: 1.0
arena_clearance: 0.9
eval_start_jitter: 0.0
eval_yaw_jitter_deg: 0.0
scenario_weights: null       # {name: weight}: training resets draw the world's scenarios by these weights,
                             #   train: false ones included (e.g. {sc1: 1.0, sc2: 1.0, link: 0.5} on wst_train);
                             #   null: the world's train: true scenarios uniformly
reward:
  mode: autonomous
  l_d: 5.0
  l_s: 0.25                    # danger-zone weight (not given in the thesis): 1.0 made a perfect Sc.2 score -551,
  l_g: 1.0                     #   below a crash at its start; 0.25 with alpha -0.05 gives Sc.1 +510 / Sc.2 +188
  alpha: -0.05                 #   (thesis Table 3.5: 503.4 / 297.9); docs/decisions.md "Reward constants"
  d_min: 0.1
  d_min_window: 20
  beta1: -0.25
  beta2: -0.125
  s_min: 0.25
  goal_reward: 100.0
  time_penalty: -0.1
  crash_reward: -100.0
  stuck_reward: -50.0          # the step that ends an episode as stuck (standing still is no cheap exit)
