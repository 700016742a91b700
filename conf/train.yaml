# Training entry point: python -m wcrl.train [algo=sac] [sensors=...] [seed=...] [-m seed=0,1,2]
defaults:
  - config
  - algo: sac
  - train: default
  - logger: csv
  - _self_

hydra:
  run:
    dir: outputs/train/${algo.name}/${now:%Y-%m-%d_%H-%M-%S}_seed${seed}
  sweep:
    dir: multirun/train/${algo.name}/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}_seed${seed}   # job number + seed: any number of overrides fits a file name; the full
                                          # override list is in each job's .hydra/overrides.yaml
