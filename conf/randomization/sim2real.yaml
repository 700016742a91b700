# @package _global_
# Domain randomisation of Sec. 4.6.2: sonar noise N(0, 0.015^2) m, chassis mass resampled every
# 10 episodes (inertia by Eq. 3.16), control period 0.05 s + Exp(mean 0.01 s).
randomization:
  mass_range: [100.0, 140.0]
  resample_every: 10
  period_jitter_mean: 0.01
sensors:
  range_sensors:
    sonar:
      noise_std: 0.015
