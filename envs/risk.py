"""State risk of the user's intended command (Sec. 4.3.3, Eq. 4.10-4.11, docs/thesis_notes.md §5).

For the noisy user command u = [v, w] (normalised, in [-1, 1]) and the range readings::

    r_v = exp(-(minFrontRange - minSafetyRange) / v)            (4.10)
    r_w = exp(-(minSideRange  - minSafetyRange) / |w|)          (4.11)

clipped to [0, 1]. minSideRange is over the side sensors on the side the user turns to (w > 0:
left, w < 0: right). Edge cases (the thesis leaves them open):

* zero intent (v == 0, resp. w == 0) -> zero risk, whatever the ranges (nothing is commanded
  toward the obstacle), even below the safety range;
* a range at or below minSafetyRange with non-zero intent -> 1 (the exponent is >= 0, clipped);
* far obstacles / +inf ranges -> close to / exactly 0;
* reverse (v < 0): the chassis has no rear sonars (docs/thesis_notes.md §1), so the front sensors say
  nothing about what is behind. ``reverse`` picks the rule:
  ``"rear_side"`` (default): minFrontRange is replaced by the minimum of the rear-most side
  sensors (the side mounts with the smallest x, both sides), the only sensors that see obstacles
  next to the rear of the chassis (the corner that swings into walls when backing out of a
  corridor or doorway); risk then grows with |v| like the forward case. It under-estimates
  obstacles straight behind, which no sensor sees. ``"zero"``: reverse risk is 0 (the KL is never
  discounted when reversing). ``"max"``: reverse risk is 1 (blind reversal always hands control to
  the agent; this is what Eq. 4.10 with a negative v and clipping gives literally).
  With no side sensors ``"rear_side"`` falls back to ``"zero"``.

``mode="footprint"`` (a variant, docs/decisions.md "A risk of what the command does"): the literal
form is above 0.5 on 96-97 % of the user's steps on the track, because its scale is 1/v (a reading 1 m
past the safety range still gives 0.37 at full speed), so Eq. 4.12 hands the track to an agent that
does not know the goal. The footprint risk is the risk of what the command does: the chassis
footprint's clearance to the readings' obstacle points under the user's command held for ``horizon``
seconds (:class:`wcrl.safety.FootprintClearance`, the prediction of the Sec. 3.5.2 safety rule), over
the points the command closes in on::

    r = exp(-(c_min - minSafetyRange) / scale),  c_min = min over closing points and instants of d

clipped to [0, 1], and 0 when the command closes in on no point below ``reach`` (driving along a
corridor wall or through a door keeps its clearance). One value for both dimensions (r_v = r_w = r):
it is the command as a whole that is safe or not. Zero intent gives 0; reversing is judged on the
points the sonars see (none behind the chair).

Sensor groups come from the mounts' yaw: front |yaw| < 75 deg, left yaw >= 75 deg, right
yaw <= -75 deg (default layout, ``wcrl.sim.sensors.default_sonar_layout``: indices 0-4 front,
5/7/9 left, 6/8/10 right, 9/10 the rear-most pair). NaN in an input raises ``ValueError`` naming
the key.
"""
from __future__ import annotations

import math

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.data import Bounded, Composite
from torchrl.envs.transforms import Transform

from .users import command_shape

__all__ = ["Risk", "sensor_groups", "passage_width", "risk_scale_stats"]

_REVERSE = ("rear_side", "zero", "max")
_MODES = ("literal", "footprint")


def sensor_groups(mounts_yaw_rad: np.ndarray, mounts_x: np.ndarray, side_deg: float = 75.0) -> dict[str, list[int]]:
    """Indices of the front, left, right and rear-most side sensors from the mount yaws (radians)."""
    yaw = np.degrees(np.arctan2(np.sin(mounts_yaw_rad), np.cos(mounts_yaw_rad)))  # wrap to (-180, 180]
    front = [i for i, y in enumerate(yaw) if abs(y) < side_deg]
    left = [i for i, y in enumerate(yaw) if y >= side_deg]
    right = [i for i, y in enumerate(yaw) if y <= -side_deg]
    sides = left + right
    rear = []
    if sides:
        xs = np.asarray(mounts_x, dtype=float)
        rear_l = [i for i in left if math.isclose(xs[i], xs[left].min(), abs_tol=1e-6)] if left else []
        rear_r = [i for i in right if math.isclose(xs[i], xs[right].min(), abs_tol=1e-6)] if right else []
        rear = sorted(rear_l + rear_r)
    return {"front": front, "left": left, "right": right, "rear": rear}


def passage_width(ranges, groups: dict[str, list[int]], mounts_y) -> np.ndarray:
    """The width of the passage the chair is in, as its side sonars see it: the nearest left reading
    plus the nearest right reading plus the lateral spread of the side mounts (the chair's width for the
    default layout: mounts on the chassis sides). A straight wall parallel to the chair reads its
    perpendicular distance (the 50-degree cone holds the perpendicular ray for yaw within +-25 deg), so
    in a corridor or a doorway the estimate is its clear width; in the open it is large (readings clip
    at the 3 m range). ``ranges`` [..., n]; ``groups`` from :func:`sensor_groups`; ``mounts_y`` the n
    mounts' y (m). Without left or right sensors: +inf."""
    r = np.asarray(ranges, dtype=float)
    left, right = groups["left"], groups["right"]
    if not left or not right:
        return np.full(r.shape[:-1], math.inf)
    y = np.asarray(mounts_y, dtype=float)
    spread = float(np.mean(y[left]) - np.mean(y[right]))
    return r[..., left].min(-1) + r[..., right].min(-1) + spread


def risk_scale_stats(risk, threshold: float = 0.5, quantiles=(10, 50, 90)) -> dict:
    """The scale of ``risk`` [N, k] (rows: steps; columns: r_v, r_w): per column its percentiles
    (``p10`` ...) and the fraction of steps above ``threshold``, and the fraction with any column above
    it (``any_above``); ``steps`` = N. An empty ``risk`` gives NaN statistics and ``steps`` 0."""
    r = np.asarray(risk, dtype=float)
    r = r.reshape(-1, r.shape[-1])
    names = ("r_v", "r_w") if r.shape[1] == 2 else tuple(f"r{i}" for i in range(r.shape[1]))
    out: dict = {"steps": int(len(r))}
    for i, name in enumerate(names):
        col = r[:, i]
        out[name] = {f"p{q}": (float(np.percentile(col, q)) if len(col) else math.nan) for q in quantiles}
        out[name]["above"] = float(np.mean(col > threshold)) if len(col) else math.nan
    out["any_above"] = float(np.mean((r > threshold).any(1))) if len(r) else math.nan
    return out


class Risk(Transform):
    """Write ``risk`` [..., 2] = [r_v, r_w] in [0, 1] from ``sonar`` and ``user_action``.

    Args:
        layout: a ``RayLayout`` (its ``mounts`` are x, y, yaw in radians, e.g.
            ``env.sim.layouts["sonar"]``), or a sequence of ``(x, y, yaw_deg)`` mounts (degrees, as
            in ``default_sonar_layout``), or None for ``default_sonar_layout(RobotParams())``.
        min_safety_range: metres (default 0.10, as ``RewardConfig.min_safety_range``).
        reverse: the rule for v < 0, see the module docstring (``mode="literal"``).
        range_key, action_key, out_key: the keys read and written.
        mode: ``"literal"`` (Eq. 4.10-4.11) or ``"footprint"`` (the module docstring).
        horizon, scale, reach: ``mode="footprint"``: the prediction horizon (s), the length scale of
            the exponential (m) and the range below which a reading is an obstacle point (m).
        v_max, w_max, robot: ``mode="footprint"``: the action scaling (m/s, rad/s) and the chassis
            (``RobotParams``; default ``RobotParams()``).
    """

    def __init__(
        self,
        layout=None,
        min_safety_range: float = 0.10,
        reverse: str = "rear_side",
        range_key: str = "sonar",
        action_key: str = "user_action",
        out_key: str = "risk",
        side_deg: float = 75.0,
        mode: str = "literal",
        horizon: float = 0.5,
        scale: float = 0.05,
        reach: float = 1.5,
        v_max: float | None = None,
        w_max: float | None = None,
        robot=None,
    ):
        super().__init__(in_keys=[range_key, action_key], out_keys=[out_key])
        if mode not in _MODES:
            raise ValueError(f"Risk mode must be one of {_MODES}, got {mode!r}")
        if not (float(scale) > 0 and float(reach) > 0):
            raise ValueError(f"Risk: scale and reach must be > 0, got {scale}, {reach}")
        if reverse not in _REVERSE:
            raise ValueError(f"Risk reverse must be one of {_REVERSE}, got {reverse!r}")
        if not float(min_safety_range) >= 0:
            raise ValueError(f"min_safety_range must be >= 0, got {min_safety_range}")
        if layout is None:
            from wcrl.sim.robot import RobotParams
            from wcrl.sim.sensors import default_sonar_layout

            layout = default_sonar_layout(RobotParams())
        if hasattr(layout, "mounts"):
            m = np.asarray(layout.mounts, dtype=float).reshape(-1, 3)
            x, yaw = m[:, 0], m[:, 2]
        else:
            m = np.asarray([tuple(t) for t in layout], dtype=float).reshape(-1, 3)
            x, yaw = m[:, 0], np.radians(m[:, 2])
        self.groups = sensor_groups(yaw, x, side_deg)
        if not self.groups["front"]:
            raise ValueError("Risk: the layout has no front sensor (|yaw| < 75 deg)")
        self.n_readings = len(m)
        self.min_safety_range = float(min_safety_range)
        self.reverse = reverse if (reverse != "rear_side" or self.groups["rear"]) else "zero"
        for name in ("front", "left", "right", "rear"):
            self.register_buffer(f"_idx_{name}", torch.tensor(self.groups[name], dtype=torch.long))
        self.mode, self.scale, self.reach = mode, float(scale), float(reach)
        self.footprint = None
        if mode == "footprint":
            from wcrl.safety import FootprintClearance
            from wcrl.sim.robot import RobotParams

            if v_max is None or w_max is None:
                raise ValueError("Risk mode 'footprint' needs v_max and w_max (the action scaling)")
            mounts = np.column_stack([m[:, 0], m[:, 1], yaw])  # yaw in radians either way
            self.footprint = FootprintClearance(mounts, v_max, w_max, robot or RobotParams(), horizon)

    @staticmethod
    def _min(r: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
        if idx.numel() == 0:
            return torch.full(r.shape[:-1], math.inf, dtype=r.dtype, device=r.device)
        return r.index_select(-1, idx.to(r.device)).amin(-1)

    def _exp_risk(self, rng: torch.Tensor, intent: torch.Tensor) -> torch.Tensor:
        """exp(-(rng - s) / intent) for intent > 0, clipped to [0, 1]; 0 where intent == 0."""
        pos = intent > 0
        r = torch.exp(-(rng - self.min_safety_range) / torch.where(pos, intent, torch.ones_like(intent)))
        r = torch.nan_to_num(r, nan=0.0, posinf=1.0).clamp(0.0, 1.0)  # inf - inf cannot occur: ranges finite or +inf
        return torch.where(pos, r, torch.zeros_like(r))

    def compute(self, ranges: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        rk, ak = self.in_keys
        if torch.isnan(ranges).any():
            raise ValueError(f"NaN in range readings {rk!r}")
        if torch.isnan(action).any():
            raise ValueError(f"NaN in user command {ak!r}")
        if ranges.shape[-1] != self.n_readings:
            raise ValueError(f"{rk!r} has {ranges.shape[-1]} readings, the layout {self.n_readings}")
        ranges = ranges.to(torch.float32)
        if self.footprint is not None:
            return self._footprint_risk(ranges, action.to(torch.float32).clamp(-1, 1))
        v, w = action[..., 0].to(torch.float32).clamp(-1, 1), action[..., 1].to(torch.float32).clamp(-1, 1)
        front = self._min(ranges, self._idx_front)
        r_v = self._exp_risk(front, v)
        if self.reverse == "rear_side":
            r_rev = self._exp_risk(self._min(ranges, self._idx_rear), -v)
        elif self.reverse == "max":
            r_rev = (v < 0).to(torch.float32)
        else:
            r_rev = torch.zeros_like(v)
        r_v = torch.where(v < 0, r_rev, r_v)
        left, right = self._min(ranges, self._idx_left), self._min(ranges, self._idx_right)
        side = torch.where(w > 0, left, right)
        r_w = self._exp_risk(side, w.abs())
        return torch.stack([r_v, r_w], -1)

    def _footprint_risk(self, ranges: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """``mode="footprint"``: exp(-(c_min - minSafetyRange) / scale) over the closing points, for both dimensions."""
        c_min = self.footprint.closing(action, ranges, self.reach).flatten(-2).amin(-1)
        r = torch.exp(-(c_min - self.min_safety_range) / self.scale).clamp(0.0, 1.0)  # exp(-inf) = 0: nothing closes in
        return torch.stack([r, r], -1)

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        rk, ak = self.in_keys
        for k in (rk, ak):
            if k not in next_tensordict.keys():
                raise KeyError(f"Risk needs {k!r} in the tensordict")
        next_tensordict.set(self.out_keys[0], self.compute(next_tensordict.get(rk), next_tensordict.get(ak)))
        return next_tensordict

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        return self._call(tensordict_reset)

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        shape, device = command_shape(observation_spec, self.in_keys[1])
        observation_spec[self.out_keys[0]] = Bounded(0.0, 1.0, shape=shape, dtype=torch.float32, device=device)
        return observation_spec
