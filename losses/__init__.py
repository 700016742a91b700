"""TorchRL loss modules of wcrl (installed as ``wcrl.losses``).

The user-compliant SAC loss of Ch. 4 lands here with the shared-control issue; the autonomous
agent uses TorchRL's own ``SACLoss`` and ``DQNLoss`` unchanged.
"""
