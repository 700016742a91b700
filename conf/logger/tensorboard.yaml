_target_: torchrl.record.loggers.TensorboardLogger
