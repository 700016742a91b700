# Real-robot deployment (Sec. 4.6, issue 6): wcrl/deploy/node.py (the ROS 1 node) and
# wcrl/deploy/sim_node.py (the hardware-in-the-loop simulated chair) share this config.
#   python -m wcrl.deploy.node deploy=real_robot deploy.checkpoint=policies/uc_sac_laggy_footprint/policy.pt
#   python -m wcrl.deploy.node deploy=real_robot deploy.trial.enabled=true deploy.trial.participant=3 deploy.trial.run=0
#   python -m wcrl.deploy.sim_node deploy=real_robot            # a simulated chair on the same topics
defaults:
  - deploy: real_robot
  - _self_
hydra:
  run:
    dir: outputs/deploy/${now:%Y-%m-%d_%H-%M-%S}
