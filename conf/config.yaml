# wcrl root config. Groups: world, robot, sensors, physics, randomization, task.
# e.g.  python -m wcrl.drive world=wst_unseen sensors=lidar seed=3
defaults:
  - world: wst_train
  - robot: spectra_xtr2
  - sensors: sonar
  - physics: default
  - randomization: none
  - task: autonomous
  - _self_

seed: 0
