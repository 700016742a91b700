# Parallel seeds on one machine: python -m wcrl.train -m hydra/launcher=local_parallel seed=0,1,2,3,4
# Each job is one process; with torch on one thread, n_jobs ~ the number of cores.
defaults:
  - joblib
n_jobs: 2
backend: loky
