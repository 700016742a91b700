# python -m wcrl.evaluate checkpoint=<path/to/best.pt> [world=wst_unseen] [eval.safety=true]
defaults:
  - config
  - _self_

checkpoint: ???
eval:
  episodes: 100
  scenarios: null          # null: the world's training scenarios (sc1, sc2 / path1, path2)
  deterministic: true      # mean action (with eval.safety: see safety_sampling)
  safety: false            # the RL(safe) mechanism of Sec. 3.5.2 (wcrl/safety.py)
  safety_range: 0.25       # m, the s_min of the danger zones (wcrl/tasks/rewards.py): readings below it are checked
  safety_horizon: 0.5      # s: the command is held this long to predict the footprint's clearance (wcrl/safety.py)
  safety_stop_clearance: 0.08  # m: a command may not take a close obstacle point nearer the footprint than this
  safety_resamples: 10     # while stopped, draw this many further (stochastic) actions from the policy before sending zero
  safety_sampling: resample  # resample: the mean action, sampled only while stopped | always: every action sampled
  start_jitter: 0.1        # m, per episode, around the scenario start
  yaw_jitter_deg: 5.0
  max_steps: null          # null: the world's max_steps
  latency_samples: 1000
  num_envs: null           # chairs run side by side (a natively batched env; episodes are seeded per chair): null = one
  draw_episodes: 3         # trajectories drawn per scenario
hydra:
  run:
    dir: outputs/evaluate/${now:%Y-%m-%d_%H-%M-%S}
