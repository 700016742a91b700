"""User interfaces that turn a person's input into the env's normalised action ``(v, w)``.

``wcrl.interfaces.head_control``: the vision-based head-control interface of Ch. 5 (Sec. 5.3),
pose-to-command logic only (no camera dependency).
"""
from .head_control import (
    HeadCalibration,
    HeadCommand,
    HeadControlConfig,
    HeadController,
    MovingAverage,
    PitchRegion,
    PitchState,
    YawRegion,
    calibrate,
    calibrate_neutral_zone,
    calibrate_yaw_range,
    continuous_yaw_rate,
)

__all__ = [
    "HeadCalibration",
    "HeadCommand",
    "HeadControlConfig",
    "HeadController",
    "MovingAverage",
    "PitchRegion",
    "PitchState",
    "YawRegion",
    "calibrate",
    "calibrate_neutral_zone",
    "calibrate_yaw_range",
    "continuous_yaw_rate",
]
