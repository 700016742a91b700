# @package _global_
# The "original SAC + agreeability" baseline of Table 4.2 (conf/algo/sac_agreeability.yaml).
defaults:
  - override /algo: sac_agreeability
