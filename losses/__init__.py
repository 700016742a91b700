"""TorchRL loss modules of wcrl (installed as ``wcrl.losses``).

``FastSACLoss`` (conf/algo/sac.yaml, the default; conf/algo/sac_torchrl.yaml keeps TorchRL's SACLoss) is TorchRL's ``SACLoss`` with a faster forward/backward
(same math, same parameters and state_dict). The user-compliant SAC loss of Ch. 4 lands here with
the shared-control issue; the autonomous agent otherwise uses TorchRL's own ``SACLoss`` and
``DQNLoss`` unchanged.
"""
from .fast_sac import FastSACLoss

__all__ = ["FastSACLoss"]
