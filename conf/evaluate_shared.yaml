# Shared-control evaluation (Sec. 4.5, Tables 4.1-4.2, Fig. 4.7): wcrl/evaluate_shared.py
#   python -m wcrl.evaluate_shared assist=policies/uc_sac_laggy_footprint/policy.pt ['users=[laggy]'] [eval.episodes=100]
#   python -m wcrl.evaluate_shared assist=none          # no assistance: the user's command is executed
defaults:
  - config
  - override task: shared_control
  - _self_

assist: none                 # an assistive checkpoint (algo uc_sac / sac_agreeability), dlaff_sonar, dlaff_lidar, or none
users: [optimal, shaky, laggy, twitchy]
eval:
  episodes: 100
  scenario: combined         # all 11 WST subgoals in one run
  num_envs: 4                # chairs stepped together (episodes are the first N to finish)
  deterministic: true        # the assistive agent's mean action (the user model samples: task.user_model)
  start_jitter: 0.1          # m, around the scenario start
  yaw_jitter_deg: 5.0
  max_steps: null            # null: the world's max_steps
  agreeability_k: 1.0        # psi = exp(-k ||a_h - a||), Eq. 4.15
  draw_episodes: 1           # trajectories drawn per user
hydra:
  run:
    dir: outputs/evaluate_shared/${now:%Y-%m-%d_%H-%M-%S}
