"""The test-time safety mechanism of Sec. 3.5.2 (Fig. 3.10).

With stochastic actions, when any range reading is below the safety threshold and the chosen
action moves the chair toward that obstacle, a zero command is sent instead. "Moves toward" is
defined here (the thesis does not): the velocity of the sensor's mount point under the command,
(v - w y_s, w x_s) in the chassis frame, has a positive component along the sensor's axis.
"""
from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from .sim.sensors import RayLayout


class SafetyFilter(TensorDictModuleBase):
    """Zero the ``action`` when it moves toward a range reading below ``threshold`` metres.

    Args:
        layout: the range sensor's :class:`RayLayout` (mount positions and axes).
        v_max, w_max: action scaling of the env (the action is normalised).
        threshold: safety range in metres (s_min).
        range_key: the raw range key (``sonar`` or ``lidar``).
    """

    def __init__(self, layout: RayLayout, v_max: float, w_max: float, threshold: float, range_key: str = "sonar"):
        super().__init__()
        self.in_keys = [range_key, "action"]
        self.out_keys = ["action", "safety_stop"]
        m = np.asarray(layout.mounts, dtype=np.float32)
        self.register_buffer("_xs", torch.from_numpy(m[:, 0].copy()))
        self.register_buffer("_ys", torch.from_numpy(m[:, 1].copy()))
        self.register_buffer("_cos", torch.from_numpy(np.cos(m[:, 2]).astype(np.float32)))
        self.register_buffer("_sin", torch.from_numpy(np.sin(m[:, 2]).astype(np.float32)))
        self.v_max, self.w_max, self.threshold, self.range_key = v_max, w_max, threshold, range_key

    def moving_toward(self, action: torch.Tensor) -> torch.Tensor:
        """Per sensor, whether the command moves its mount point toward its axis (bool [..., n])."""
        v = action[..., :1] * self.v_max
        w = action[..., 1:2] * self.w_max
        vx = v - w * self._ys
        vy = w * self._xs
        return (vx * self._cos + vy * self._sin) > 1e-6

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        action = td.get("action")
        close = td.get(self.range_key) < self.threshold
        stop = (close & self.moving_toward(action)).any(-1, keepdim=True)
        td.set("action", torch.where(stop, torch.zeros_like(action), action))
        td.set("safety_stop", stop)
        return td
