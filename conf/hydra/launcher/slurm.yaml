# Slurm through submitit: python -m wcrl.train -m hydra/launcher=slurm hydra.launcher.partition=<p> seed=0,1,2,3,4
defaults:
  - submitit_slurm
timeout_min: 1440
cpus_per_task: 4
mem_gb: 16
nodes: 1
tasks_per_node: 1
gpus_per_node: 0
partition: null
