# python -m wcrl.evaluate checkpoint=<path/to/best.pt> [world=wst_unseen] [eval.safety=true]
defaults:
  - config
  - _self_

checkpoint: ???
eval:
  episodes: 100
  scenarios: null          # null: the world's training scenarios (sc1, sc2 / path1, path2)
  deterministic: true      # mean action; eval.safety=true samples (Sec. 3.5.2)
  safety: false            # the RL(safe) mechanism of Sec. 3.5.2 (wcrl/safety.py)
  safety_range: 0.25       # m, the s_min of the danger zones (wcrl/tasks/rewards.py)
  start_jitter: 0.1        # m, per episode, around the scenario start
  yaw_jitter_deg: 5.0
  max_steps: null          # null: the world's max_steps
  latency_samples: 1000
  draw_episodes: 3         # trajectories drawn per scenario
hydra:
  run:
    dir: outputs/evaluate/${now:%Y-%m-%d_%H-%M-%S}
