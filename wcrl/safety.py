"""The test-time safety mechanism of Sec. 3.5.2 (Fig. 3.10).

With stochastic actions, when any range reading is below the safety threshold (s_min) and the chosen
action moves the chair toward that obstacle, a zero command is sent instead. The thesis does not
define "moves toward"; the first version here (the sensor's mount point moving along its axis)
stopped the chair at every tight spot: in a 90 cm door (0.13 m of side clearance, below s_min)
driving straight on moves the side sonars' mounts forward and, for the front-corner sonars, toward
their axis, so the chair never moved again (RL(safe) 0 % everywhere; docs/decisions.md, "A safety
mechanism without deadlock").

The rule now judges what the command does to the **chassis footprint's clearance** over a short
horizon. Each reading below ``threshold`` is taken as an obstacle point at the centre of its cone
(the DLAFF convention of Sec. 4.5.2). The chair's pose is predicted under the command held for
``horizon`` seconds (exact unicycle arcs at ``steps`` instants), and the distance from each point
to the footprint rectangle (``robot.length`` x ``robot.width``, ``rear_overhang`` behind the axle) is
computed at each instant. The command is unsafe when, for some close point, that distance falls
below ``stop_clearance`` *and* below its present value: a command that slides past a door jamb or
along a corridor wall keeps its clearance and passes; one that closes in on an obstacle is stopped
before the crash range (0.05 m).

While stopped, the chair samples again (Fig. 3.10 samples stochastic actions): with ``policy``
given, :class:`SafetyFilter` draws up to ``resamples`` further actions from it, always stochastic
(``ExplorationType.RANDOM``), for the rows whose action was unsafe and sends the first safe one; only
when none is safe does it send zero. The first action is whatever the caller's exploration type
gives: ``wcrl.evaluate`` uses the mean action unless ``eval.safety_sampling=always`` (every action
sampled, the literal reading of Sec. 3.5.2). Sampling every action loses the policy's own skill:
the last SAC baseline checkpoint completed Sc.1 in 8 of 8 episodes with the mean action and in 0 of
8 sampled (4 of 6 goals each, then stuck in the bay; the filter never fired in 6 of them), so the
default keeps the mean action and samples only to get out of a stop (docs/decisions.md).
"""
from __future__ import annotations

import math

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from .sim.robot import RobotParams
from .sim.sensors import RayLayout


class FootprintClearance(torch.nn.Module):
    """The chassis footprint's clearance to the obstacle points of range readings, now and under a
    command held for ``horizon`` seconds (exact unicycle arcs at ``steps`` instants): the prediction of
    :class:`SafetyFilter` (Sec. 3.5.2) and of the footprint risk (``wcrl.envs.risk``, ``mode=footprint``).

    Each reading below ``reach`` is an obstacle point at the centre of its cone (the DLAFF convention of
    Sec. 4.5.2); the footprint is the ``robot.length`` x ``robot.width`` rectangle, ``rear_overhang``
    behind the axle. Commands are normalised (``v_max``, ``w_max`` scale them)."""

    def __init__(self, layout, v_max: float, w_max: float, robot: RobotParams | None = None, horizon: float = 0.5,
                 steps: int = 5):
        super().__init__()
        if not (horizon > 0 and steps >= 1):
            raise ValueError(f"footprint prediction: need horizon > 0 and steps >= 1, got {horizon}, {steps}")
        robot = robot or RobotParams()
        m = np.asarray(layout.mounts if hasattr(layout, "mounts") else layout, dtype=np.float32).reshape(-1, 3)
        for name, arr in (("_xs", m[:, 0]), ("_ys", m[:, 1]), ("_cos", np.cos(m[:, 2])), ("_sin", np.sin(m[:, 2]))):
            self.register_buffer(name, torch.as_tensor(np.ascontiguousarray(arr), dtype=torch.float32))
        self.register_buffer("_t", torch.linspace(horizon / steps, horizon, steps))
        self.box = (-robot.rear_overhang, robot.length - robot.rear_overhang, -robot.width / 2, robot.width / 2)
        self.v_max, self.w_max = float(v_max), float(w_max)

    def _footprint_distance(self, px: torch.Tensor, py: torch.Tensor) -> torch.Tensor:
        x0, x1, y0, y1 = self.box
        dx = torch.clamp(torch.maximum(x0 - px, px - x1), min=0.0)
        dy = torch.clamp(torch.maximum(y0 - py, py - y1), min=0.0)
        return torch.hypot(dx, dy)

    def forward(self, action: torch.Tensor, ranges: torch.Tensor, reach: float):
        """``(d0 [..., n], d [..., n, k], close [..., n])``: each reading's point's clearance now, at the
        ``k`` instants of the horizon, and whether the reading is below ``reach``."""
        close = ranges < reach
        r = ranges.clamp(max=reach)
        px = self._xs + r * self._cos  # obstacle points in the chassis frame, [..., n]
        py = self._ys + r * self._sin
        d0 = self._footprint_distance(px, py)
        v = action[..., :1] * self.v_max  # [..., 1]
        w = action[..., 1:2] * self.w_max
        t = self._t  # [k]
        th = w.unsqueeze(-1) * t  # [..., 1, k]
        small = w.abs().unsqueeze(-1) < 1e-6
        w_safe = torch.where(small, torch.ones_like(w.unsqueeze(-1)), w.unsqueeze(-1))
        vv = v.unsqueeze(-1)
        x = torch.where(small, vv * t, vv / w_safe * torch.sin(th))
        y = torch.where(small, torch.zeros_like(th), vv / w_safe * (1 - torch.cos(th)))
        c, s = torch.cos(th), torch.sin(th)
        qx, qy = px.unsqueeze(-1) - x, py.unsqueeze(-1) - y  # [..., n, k]
        lx, ly = c * qx + s * qy, -s * qx + c * qy  # into the predicted chassis frame
        return d0, self._footprint_distance(lx, ly), close

    def closing(self, action: torch.Tensor, ranges: torch.Tensor, reach: float) -> torch.Tensor:
        """The predicted clearance ``d`` [..., n, k] where the command closes in on a reading below
        ``reach`` (lower than its clearance now), +inf elsewhere: the points both the safety rule and
        the footprint risk judge."""
        d0, d, close = self(action, ranges, reach)
        closer = (d < d0.unsqueeze(-1) - 1e-4) & close.unsqueeze(-1)
        return torch.where(closer, d, torch.full_like(d, math.inf))


class SafetyFilter(TensorDictModuleBase):
    """Zero (or resample) the ``action`` when it closes in on a range reading below ``threshold``.

    Args:
        layout: the range sensor's :class:`RayLayout` (mount positions and axes).
        v_max, w_max: action scaling of the env (the action is normalised).
        threshold: safety range in metres (s_min): readings below it are checked.
        range_key: the raw range key (``sonar`` or ``lidar``).
        robot: the chair's footprint (default :class:`RobotParams`).
        horizon, steps: prediction horizon (s) and the instants checked in it.
        stop_clearance: the footprint clearance (m) a command may not take a close point below
            (when it also lowers it).
        policy: the stochastic policy to draw again from while stopped (None: zero at once).
        resamples: draws from ``policy`` per step before sending zero.
    """

    def __init__(self, layout: RayLayout, v_max: float, w_max: float, threshold: float, range_key: str = "sonar",
                 robot: RobotParams | None = None, horizon: float = 0.5, steps: int = 5, stop_clearance: float = 0.08,
                 policy=None, resamples: int = 0):
        super().__init__()
        if not (horizon > 0 and steps >= 1 and stop_clearance >= 0 and resamples >= 0):
            raise ValueError(f"safety filter: need horizon > 0, steps >= 1, stop_clearance >= 0, resamples >= 0; "
                             f"got {horizon}, {steps}, {stop_clearance}, {resamples}")
        if resamples and policy is None:
            raise ValueError("safety filter: resamples > 0 needs the policy to sample from")
        self.policy = policy
        self.resamples = int(resamples)
        self.in_keys = ([*policy.in_keys] if policy is not None else ["action"]) + [range_key]
        self.out_keys = ["action", "safety_stop"]
        self.clearance = FootprintClearance(layout, v_max, w_max, robot, horizon, steps)
        self.threshold, self.range_key = threshold, range_key
        self.stop_clearance = float(stop_clearance)

    def unsafe(self, action: torch.Tensor, ranges: torch.Tensor) -> torch.Tensor:
        """Whether ``action`` takes the footprint closer than ``stop_clearance`` to a close reading's
        obstacle point, and closer than it is now, within the horizon (bool [..., 1])."""
        bad = self.clearance.closing(action, ranges, self.threshold) < self.stop_clearance
        return bad.flatten(-2).any(-1, keepdim=True)

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        if self.policy is not None:
            td = self.policy(td)
        ranges = td.get(self.range_key)
        action = td.get("action")
        stop = self.unsafe(action, ranges)
        for _ in range(self.resamples):
            if not bool(stop.any()):
                break
            with set_exploration_type(ExplorationType.RANDOM):
                again = self.policy(td.clone(False)).get("action")
            ok = stop & ~self.unsafe(again, ranges)
            action = torch.where(ok, again, action)
            stop = stop & ~ok
        td.set("action", torch.where(stop, torch.zeros_like(action), action))
        td.set("safety_stop", stop)
        return td
