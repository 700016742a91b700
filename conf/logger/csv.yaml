# TorchRL CSV logger: no account, no network.
_target_: torchrl.record.loggers.CSVLogger
