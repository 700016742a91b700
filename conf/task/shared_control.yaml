# Shared control (Sec. 4.4): reward Eq. 4.13-4.14 (constants not given in the thesis).
defaults:
  - autonomous
  - _self_
reward:
  mode: shared_control
  survival: 0.1
  l_p: -0.5
  k: 5.0
  min_safety_range: 0.25
  l_v: 0.2
  crash_reward: -100.0
