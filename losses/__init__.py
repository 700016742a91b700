"""TorchRL loss modules of wcrl (installed as ``wcrl.losses``).

``FastSACLoss`` (conf/algo/sac.yaml, the default; conf/algo/sac_torchrl.yaml keeps TorchRL's SACLoss) is TorchRL's ``SACLoss`` with a faster forward/backward
(same math, same parameters and state_dict). ``UserCompliantSACLoss`` (conf/algo/uc_sac.yaml) is the
user-compliant SAC of Ch. 4 (Sec. 4.3, Algorithm 7): the entropy term replaced by the risk-discounted
KL from the user prior, with a dual-ascent temperature; it runs on FastSACLoss's kernel where that
applies. ``FusedSoftUpdate`` is TorchRL's ``SoftUpdate`` with the Polyak step as one fused op. The autonomous agent otherwise uses TorchRL's own ``SACLoss`` and ``DQNLoss`` unchanged.

A new loss: a module here, exported below, its dotted name in ``ALLOWED_TARGETS`` of
``wcrl/safe_config.py`` and a ``conf/algo/<name>.yaml`` naming it (docs/extending.md has a worked example).
"""
from .fast_sac import FastSACLoss
from .target_update import FusedSoftUpdate
from .user_compliant_sac import UserCompliantSACLoss

__all__ = ["FastSACLoss", "FusedSoftUpdate", "UserCompliantSACLoss"]
