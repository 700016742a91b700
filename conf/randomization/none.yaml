mass_range: null
resample_every: 10
period_jitter_mean: 0.0
