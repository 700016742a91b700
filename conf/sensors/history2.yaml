# Ablation (Table 3.5, "+2 past"): the current observation and the two past ones (CatFrames, N=3).
defaults:
  - sonar
  - _self_
history: 3
