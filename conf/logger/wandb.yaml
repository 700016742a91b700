# TorchRL wandb logger, offline unless WANDB_MODE / wandb login say otherwise (sync later with `wandb sync`).
_target_: torchrl.record.loggers.WandbLogger
offline: true
project: wcrl
