# Shared control (Sec. 4.4): reward Eq. 4.13-4.14 (constants not given in the thesis).
# make_env builds (wcrl.envs.shared_control): WheelchairEnv -> AutonomousUser (user_model) -> the
# user noise model (the `user` group) -> Risk (risk) -> UserPrior (prior) -> the 17-value
# observation below. The simulated user: user=optimal (default)|shaky|laggy|twitchy (the `user`
# group, placed at the top-level key `user`); user=none raises a clear error.
defaults:
  - autonomous
  - /user@_global_.user: optimal
  - _self_
reward:
  mode: shared_control
  survival: 0.1
  l_p: -0.5
  k: 10.0                      # the chair centred in the track's 1 m corridor (0.18 m to the walls) at full
                               #   speed earns > 0 per step (k 5 with 0.25 m: -0.41; docs/decisions.md
                               #   "The shared-control reward's safety range")
  min_safety_range: 0.10       # m, "collision imminent" (Sec. 4.3.3): between the crash range (0.05) and
                               #   the 0.13 m a 0.9 m door leaves each side; also the risk's (Eq. 4.10-4.11)
  l_v: 0.2                     # crash_reward (-100) and the rest: autonomous.yaml's
# The simulated user's clean command (Sec. 4.2): the frozen autonomous SAC policy, the Chapter 3
# generalist (issue 17: the best Chapter 3 policy on the track, its 4.65M state since 2026-12-24, and the
# one trained in the buildings the assistive agents train in; docs/results/chapter4.md). A relative
# checkpoint path is tried against the working directory, Hydra's original working directory and
# the wcrl project root. deterministic: false = the stochastic policy (the thesis's user).
user_model:
  checkpoint: policies/generalist/policy.pt
  deterministic: false
# The user-intent prior (Eq. 4.1): N(user_action, scale^2) per dimension (scale: one value or
# [s_v, s_w]); window: n fits the Gaussian to the last n commands instead (Sec. 4.2.2), null: fixed.
prior:
  scale: 0.3
  window: null
  min_scale: 0.05             # window: the fitted std is at least this
# State risk of the user's command (Sec. 4.3.3, Eq. 4.10-4.11): reverse = rear_side | zero | max
# (envs/risk.py); enabled: false writes risk = 0 (the no-risk ablation of Fig. 4.7).
# mode: literal (Eq. 4.10-4.11) | footprint (the variant: how close the command takes the chassis
# footprint to what the sonars see, within horizon s; docs/decisions.md "A risk of what the command does")
risk:
  min_safety_range: ${task.reward.min_safety_range}
  reverse: rear_side
  side_deg: 75.0               # sonars at |bearing| >= this count as side sonars (envs/risk.py)
  enabled: true
  mode: literal
  horizon: 0.5                 # footprint: s the command is held for
  scale: 0.05                  # footprint: m, r = exp(-(c_min - min_safety_range) / scale)
  reach: 1.5                   # footprint: m, readings below this are obstacle points
# The shared-control agent's 17 normalised values (Sec. 4.4): 11 sonars, v and w from odometry, the
# user's (noisy) command, its risk. No IMU and no goal: the agent never sees the user's goal.
observation:
  - {key: sonar, low: 0.0, high: 3.0}
  - {key: velocity, low: ['${neg:${robot.max_linear_speed}}', '${neg:${robot.max_angular_speed}}'], high: ['${robot.max_linear_speed}', '${robot.max_angular_speed}']}
  - {key: user_action, low: -1.0, high: 1.0}
  - {key: risk, low: 0.0, high: 1.0}
