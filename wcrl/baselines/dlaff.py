"""DLAFF: the Dynamic Localized Adjustable Force Field shared controller (Sec. 4.5.2, Eq. 4.16).

The APF-family baseline of Table 4.3 ("APF-Sonar", "APF-LiDAR"; Sec. 2.2.3 for the family). It
takes the user's normalised command (v, w) in [-1, 1]^2, the range readings of one sensor group
and the measured velocity, and returns the command with its drive outputs damped by a repulsive
field around the chair. Stateless: one call per control step, batched over any leading dims.

Geometry (chassis frame of :mod:`wcrl.sim.robot`: origin O at the drive-axle midpoint, x forward,
y left). The *reference point* r is the chassis-box centre (``RobotParams.chassis_center``, 0.25 m
ahead of the axle for the default chair); both ellipses are centred on it.

1. **Obstacle points.** Reading i of a sensor with mount (x_i, y_i, yaw_i) at range rho_i gives
   P_i = (x_i + rho_i cos yaw_i, y_i + rho_i sin yaw_i). For the sonars the obstacle is assumed at
   the centre of the 50-degree cone (Sec. 4.5.2: the sonar gives no angle); for the LiDAR each
   beam has its exact angle. Readings within ``clear_tolerance`` of the sensor's max range are
   "no echo" and ignored.
2. **Active window: two velocity-dependent ellipses** around r (Fig. 4.5). The inner one contains
   the chassis box (by default the minimum-area ellipse around it: semi-axes sqrt(2) L/2 and
   sqrt(2) W/2); the outer one, ``outer_margin_x`` / ``outer_margin_y`` larger at rest, bounds the
   field. Each ellipse is made of four quarter-ellipses (one per quadrant, continuous on the axes)
   so that it can grow *in the direction of motion only*: with the measured velocity (v, w),
   the front semi-axis grows by ``gain_v * max(v, 0)``, the rear one by ``gain_v * max(-v, 0)``,
   the left semi-axis by ``gain_w * max(w, 0)`` and the right one by ``gain_w * max(-w, 0)`` (the
   side the front, the chassis's long lever arm about O, swings to).
3. **Field, Eq. 4.16.** Along the ray from r through P, with p = |P - r|, R the distance from r to
   the outer ellipse and R_in to the inner one: F_raw(p) = 1 - 1/exp((R - p)/k) for p < R and
   0 beyond the outer ellipse. With ``normalize`` (default) F = F_raw(p) / F_raw(R_in), clipped to
   [0, 1], so that F rises continuously from 0 on the outer ellipse to exactly 1 (full stop) on
   the inner one and stays 1 inside it; without it F = F_raw outside the inner ellipse and 1 on
   or inside it (Eq. 4.16 literally, with a step to 1 at the inner ellipse).
4. **Nearest obstacle per quadrant** of P - r (front-left, front-right, rear-left, rear-right;
   "front" is dx >= 0, "left" dy >= 0): the point with the largest F; among points inside the
   inner ellipse (F clipped to 1) the deepest one.
5. **Damping rule** (the thesis says only that the force "along P - r" damps the motor drive
   outputs; this is the rule chosen here). For the four selected obstacles, with u = (P - r)/p:

   - linear: ``d_v = F * clip(sign(v_cmd) * u_x / cos(theta_full), 0, 1)``: an obstacle damps the
     commanded direction of travel only (front quadrants forward, rear quadrants reverse), fully
     when it lies within ``theta_full`` of the axis as seen from r (default: the chassis corner
     direction, atan(W/L) = 30.2 degrees), then falling as cos of its bearing to 0 abeam;
   - angular: from rigid-body kinematics of the turn about O: Q is the chassis-box point nearest
     to P and n = (P - Q)/|P - Q| (u if P is inside the box); a unit turn moves Q toward P at
     s = (z x Q) . n metres per radian, and ``d_w = F * clip(sign(w_cmd) * s / full_swing_lever,
     0, 1)``: only the turn that swings the chassis toward the obstacle is damped (e.g. a left
     turn for an obstacle beside the front-left, a right turn for one beside the rear-left,
     neither for one straight ahead or behind). Obstacles farther from O than the chassis's swept
     radius (its farthest corner) plus ``swing_margin`` cannot be hit by turning: s = 0.

   The four quadrants combine by the maximum: v_out = v_cmd (1 - max d_v), w_out = w_cmd (1 -
   max d_w). Damping only scales the user's command toward 0 (never reverses it), so with every
   reading clear the output is the input exactly.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Mapping

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from ..options import dataclass_from_mapping
from ..sim.robot import RobotParams
from ..sim.sensors import RangeSensorConfig, RayLayout, build_layout

QUADRANTS = ("front_left", "front_right", "rear_left", "rear_right")


@dataclass
class DLAFFConfig:
    """DLAFF parameters (Sec. 4.5.2). Lengths in metres; none of the values is given in the thesis.

    Defaults are for the Spectra XTR2-like chair (1.10 x 0.64 m) and are mirrored in
    ``conf/baseline/dlaff_*.yaml``.
    """

    #: Eq. 4.16 steepness k (m). Small k: F saturates near the outer ellipse (stiff, early braking);
    #: large k: F is nearly linear between the ellipses. With k = 0.2 and a 0.5 m wide field,
    #: the midpoint gives F = 0.69 (normalised).
    k: float = 0.2
    #: Scale Eq. 4.16 so that F = 1 exactly on the inner ellipse (continuous full stop). False:
    #: Eq. 4.16 as printed outside the inner ellipse, F = 1 on or inside it.
    normalize: bool = True
    #: Inner-ellipse semi-axes at rest along x and y (m). None: the minimum-area ellipse around
    #: the chassis box, sqrt(2) * L/2 = 0.778 and sqrt(2) * W/2 = 0.453, plus ``inner_margin``.
    #: Given values must contain the chassis box (checked).
    inner_a: float | None = None
    inner_b: float | None = None
    inner_margin: float = 0.0  #: added to both derived inner semi-axes (m)
    outer_margin_x: float = 0.5  #: outer minus inner semi-axis along x at rest (m), > 0
    outer_margin_y: float = 0.25  #: outer minus inner semi-axis along y at rest (m), > 0
    #: Growth of the semi-axis in the direction of travel per m/s of measured linear speed (s).
    #: Inner 0.25 s: +0.17 m at 0.67 m/s (about the 0.28 m braking distance at 0.8 m/s^2, less
    #: the field's own ramp); outer 0.75 s: +0.50 m, so the field starts ~1.8 m ahead at full speed.
    inner_gain_v: float = 0.25
    outer_gain_v: float = 0.75
    #: Growth of the lateral semi-axis on the side the front swings to, per rad/s (m s/rad).
    inner_gain_w: float = 0.05
    outer_gain_w: float = 0.2
    #: Bearing from the axis (seen from r) within which an obstacle damps v fully (deg).
    #: None: the chassis-corner direction atan2(inner_b, inner_a) (30.2 deg by default).
    full_linear_angle_deg: float | None = None
    #: Swing speed of the nearest chassis point toward the obstacle (m per rad of turn) from which
    #: an obstacle damps w fully; weaker swings damp proportionally.
    full_swing_lever: float = 0.3
    #: Obstacles beyond the chassis's swept radius about the axle plus this margin (m) do not damp w.
    swing_margin: float = 0.05
    #: Readings >= max_range - clear_tolerance (m) are "no echo".
    clear_tolerance: float = 1e-3

    @classmethod
    def from_mapping(cls, cfg: Mapping[str, Any] | None) -> "DLAFFConfig":
        out = dataclass_from_mapping(cls, cfg, "dlaff")
        out.validate()
        return out

    def validate(self) -> None:
        def num(name: str, value: Any, *, positive: bool) -> None:
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"dlaff {name}={value!r} must be a finite number")
            if positive and not value > 0:
                raise ValueError(f"dlaff {name}={value!r} must be > 0")
            if not positive and value < 0:
                raise ValueError(f"dlaff {name}={value!r} must be >= 0")

        for name in ("k", "outer_margin_x", "outer_margin_y", "full_swing_lever"):
            num(name, getattr(self, name), positive=True)
        for name in ("inner_margin", "inner_gain_v", "outer_gain_v", "inner_gain_w", "outer_gain_w",
                     "swing_margin", "clear_tolerance"):
            num(name, getattr(self, name), positive=False)
        for name in ("inner_a", "inner_b"):
            if getattr(self, name) is not None:
                num(name, getattr(self, name), positive=True)
        if not isinstance(self.normalize, bool):
            raise ValueError(f"dlaff normalize={self.normalize!r} must be true or false")
        if self.outer_gain_v < self.inner_gain_v or self.outer_gain_w < self.inner_gain_w:
            raise ValueError("dlaff outer_gain_v/outer_gain_w must be >= inner_gain_v/inner_gain_w "
                             "(the outer ellipse must stay outside the inner one at every speed)")
        if self.full_linear_angle_deg is not None:
            num("full_linear_angle_deg", self.full_linear_angle_deg, positive=True)
            if not self.full_linear_angle_deg < 90:
                raise ValueError(f"dlaff full_linear_angle_deg={self.full_linear_angle_deg!r} must be in (0, 90)")


class DLAFF:
    """DLAFF shared controller (Sec. 4.5.2, Eq. 4.16) for one range-sensor group.

    Args:
        layout: the sensor group's :class:`RayLayout` (``build_layout(name, RangeSensorConfig(...),
            robot)``): its ``mounts`` give each reading's (x, y, yaw) and its config the max range.
        config: a :class:`DLAFFConfig` or a mapping of its fields.
        robot: the chair's :class:`RobotParams` (chassis box, reference point).
        sensor_key: the raw key of the readings (default: the layout's name, ``sonar``/``lidar``).

    ``damp(action, ranges, velocity)`` works on tensors (or arrays) of shapes [..., 2], [..., n],
    [..., 2]; ``__call__`` on a dict / TensorDict of raw keys (see :meth:`__call__`).
    """

    def __init__(self, layout: RayLayout, config: DLAFFConfig | Mapping | None = None,
                 robot: RobotParams | None = None, sensor_key: str | None = None):
        self.config = config if isinstance(config, DLAFFConfig) else DLAFFConfig.from_mapping(config)
        self.config.validate()
        self.robot = robot if robot is not None else RobotParams()
        self.layout = layout
        self.sensor_key = sensor_key or layout.name
        cfg, rb = self.config, self.robot
        mounts = np.asarray(layout.mounts, dtype=np.float64).reshape(-1, 3)
        if mounts.shape[0] != layout.n_readings:
            raise ValueError(f"layout {layout.name!r} has {mounts.shape[0]} mounts for {layout.n_readings} readings")
        self.n_readings = layout.n_readings
        self.max_range = float(layout.config.max_range)
        # chassis box in the chassis frame, reference point r = its centre
        self.box_x = (-rb.rear_overhang, rb.length - rb.rear_overhang)
        self.box_y = (-rb.width / 2, rb.width / 2)
        self.ref = (rb.chassis_center[0], 0.0)
        hx, hy = rb.length / 2, rb.width / 2
        self.inner_a = cfg.inner_a if cfg.inner_a is not None else math.sqrt(2) * hx + cfg.inner_margin
        self.inner_b = cfg.inner_b if cfg.inner_b is not None else math.sqrt(2) * hy + cfg.inner_margin
        if (hx / self.inner_a) ** 2 + (hy / self.inner_b) ** 2 > 1 + 1e-9:
            raise ValueError(f"dlaff inner ellipse ({self.inner_a}, {self.inner_b}) does not contain the "
                             f"{rb.length} x {rb.width} m chassis (needs (L/2/a)^2 + (W/2/b)^2 <= 1)")
        self.outer_a = self.inner_a + cfg.outer_margin_x
        self.outer_b = self.inner_b + cfg.outer_margin_y
        angle = (math.radians(cfg.full_linear_angle_deg) if cfg.full_linear_angle_deg is not None
                 else math.atan2(self.inner_b, self.inner_a))
        self.cos_full = math.cos(angle)
        self.swept_radius = math.hypot(max(abs(x) for x in self.box_x), hy)
        self._mx, self._my = mounts[:, 0], mounts[:, 1]
        self._cos, self._sin = np.cos(mounts[:, 2]), np.sin(mounts[:, 2])

    # ------------------------------------------------------------------ construction helpers
    @classmethod
    def from_sensor(cls, sensor: RangeSensorConfig | Mapping | str = "sonar", config: DLAFFConfig | Mapping | None = None,
                    robot: RobotParams | Mapping | None = None, sensor_key: str | None = None) -> "DLAFF":
        """Build the layout from a sensor config (``"sonar"``, ``"lidar"`` or a RangeSensorConfig/mapping).

        The string ``"lidar"`` means the shipped ablation scanner (``conf/sensors/lidar.yaml``:
        180 degrees, 91 beams, 5.6 m); ``"sonar"`` the default 11 sonars.
        """
        robot = robot if isinstance(robot, RobotParams) else RobotParams.from_mapping(robot)
        if isinstance(sensor, str):
            key = sensor_key or sensor
            if sensor == "sonar":
                sensor = RangeSensorConfig()
            elif sensor == "lidar":
                sensor = RangeSensorConfig(kind="lidar", mount_height=0.25, fov_deg=180.0, n_beams=91,
                                           max_range=5.6, min_range=0.02)
            else:
                raise ValueError(f"unknown sensor {sensor!r}; expected 'sonar', 'lidar' or a sensor config")
        else:
            sensor = sensor if isinstance(sensor, RangeSensorConfig) else RangeSensorConfig.from_mapping(sensor)
            key = sensor_key or sensor.kind
        return cls(build_layout(key, sensor, robot), config, robot, key)

    # ------------------------------------------------------------------ core
    def _tensor(self, x: Any, name: str, last: int, like: torch.Tensor | None = None) -> torch.Tensor:
        t = torch.as_tensor(x)
        if not t.is_floating_point():
            t = t.to(torch.get_default_dtype() if like is None else like.dtype)
        if t.ndim == 0 or t.shape[-1] != last:
            raise ValueError(f"{name!r} must have {last} values in its last dim, got shape {tuple(t.shape)}")
        if not torch.isfinite(t).all():
            raise ValueError(f"{name!r} contains NaN or inf: {t.tolist() if t.numel() <= 32 else '...'}")
        return t

    def damp(self, action: Any, ranges: Any, velocity: Any, *, action_key: str = "action",
             info: bool = False):
        """Damped command (Sec. 4.5.2): ``action`` [..., 2] normalised (v, w); ``ranges`` [..., n]
        metres; ``velocity`` [..., 2] measured (v, w) in m/s, rad/s. Returns the damped action
        (same dtype as ``action``), and with ``info`` also a dict of the per-quadrant force F
        (Eq. 4.16) ``force`` [..., 4] (in the order of ``QUADRANTS``), the selected obstacle
        points ``points`` [..., 4, 2] (NaN where a quadrant is clear) and the damping factors
        ``damping`` [..., 2] = (max d_v, max d_w).
        Raises ValueError naming the key on NaN/inf input or a wrong shape."""
        cfg = self.config
        act = self._tensor(action, action_key, 2)
        rng = self._tensor(ranges, self.sensor_key, self.n_readings)
        vel = self._tensor(velocity, "velocity", 2)
        dt = torch.promote_types(torch.promote_types(rng.dtype, act.dtype), torch.float32)
        dev = rng.device
        rng, vel = rng.to(dt), vel.to(device=dev, dtype=dt)
        batch = torch.broadcast_shapes(act.shape[:-1], rng.shape[:-1], vel.shape[:-1])
        rng = rng.expand(*batch, self.n_readings)
        vel = vel.expand(*batch, 2)
        c = lambda a: torch.as_tensor(a, dtype=dt, device=dev)  # noqa: E731

        valid = rng < self.max_range - cfg.clear_tolerance
        rho = rng.clamp_min(0.0)
        px = c(self._mx) + rho * c(self._cos)
        py = c(self._my) + rho * c(self._sin)
        dx, dy = px - self.ref[0], py - self.ref[1]
        p = torch.hypot(dx, dy).clamp_min(1e-9)
        ux, uy = dx / p, dy / p
        front, left = dx >= 0, dy >= 0

        # velocity-dependent quarter-ellipse semi-axes, [..., 1]
        v, w = vel[..., 0:1], vel[..., 1:2]
        fwd, rev, lft, rgt = v.clamp_min(0), (-v).clamp_min(0), w.clamp_min(0), (-w).clamp_min(0)

        def radius(a0: float, b0: float, gv: float, gw: float) -> torch.Tensor:
            a = torch.where(front, a0 + gv * fwd, a0 + gv * rev)
            b = torch.where(left, b0 + gw * lft, b0 + gw * rgt)
            return torch.rsqrt((ux / a) ** 2 + (uy / b) ** 2)

        r_in = radius(self.inner_a, self.inner_b, cfg.inner_gain_v, cfg.inner_gain_w)
        r_out = radius(self.outer_a, self.outer_b, cfg.outer_gain_v, cfg.outer_gain_w)
        # Eq. 4.16: F = 1 - 1/exp((R - p)/k), 0 beyond the outer ellipse, 1 from the inner one in
        f_raw = -torch.expm1(-(r_out - p).clamp_min(0) / cfg.k)
        inside = p <= r_in
        if cfg.normalize:
            f = (f_raw / -torch.expm1(-(r_out - r_in) / cfg.k)).clamp(0.0, 1.0)
        else:
            f = f_raw
        f = torch.where(inside, torch.ones_like(f), f)
        f = torch.where(valid, f, torch.zeros_like(f))

        # nearest obstacle per quadrant: largest F; inside the inner ellipse, the deepest
        key = torch.where(inside, 1.0 + (r_in - p), f)
        quad = (~front).long() * 2 + (~left).long()
        sel_f, sel_x, sel_y = [], [], []
        for q in range(4):
            masked = torch.where(valid & (quad == q), key, torch.full_like(key, -1.0))
            best, idx = masked.max(dim=-1, keepdim=True)
            found = best >= 0
            sel_f.append(torch.where(found, f.gather(-1, idx), torch.zeros_like(best)))
            nan = torch.full_like(best, float("nan"))
            sel_x.append(torch.where(found, px.gather(-1, idx), nan))
            sel_y.append(torch.where(found, py.gather(-1, idx), nan))
        fq = torch.cat(sel_f, -1)  # [..., 4]
        qx, qy = torch.cat(sel_x, -1), torch.cat(sel_y, -1)
        found = ~torch.isnan(qx)
        qx0, qy0 = torch.where(found, qx, torch.zeros_like(qx)), torch.where(found, qy, torch.zeros_like(qy))

        a_cmd = act.to(device=dev, dtype=dt).expand(*batch, 2)
        sv, sw = torch.sign(a_cmd[..., 0:1]), torch.sign(a_cmd[..., 1:2])
        # linear: along P - r, in the commanded direction of travel
        dxq, dyq = qx0 - self.ref[0], qy0 - self.ref[1]
        pq = torch.hypot(dxq, dyq).clamp_min(1e-9)
        wv = (sv * dxq / pq / self.cos_full).clamp(0.0, 1.0)
        # angular: swing of the nearest chassis point toward P under a turn about the axle
        cx = qx0.clamp(*self.box_x)
        cy = qy0.clamp(*self.box_y)
        ex, ey = qx0 - cx, qy0 - cy
        e = torch.hypot(ex, ey)
        in_box = e < 1e-6
        nx = torch.where(in_box, dxq / pq, ex / e.clamp_min(1e-9))
        ny = torch.where(in_box, dyq / pq, ey / e.clamp_min(1e-9))
        swing = -cy * nx + cx * ny
        reachable = torch.hypot(qx0, qy0) <= self.swept_radius + cfg.swing_margin
        ww = torch.where(reachable, (sw * swing / cfg.full_swing_lever).clamp(0.0, 1.0), torch.zeros_like(swing))
        d_v = (fq * wv).amax(-1, keepdim=True)
        d_w = (fq * ww).amax(-1, keepdim=True)
        out = a_cmd * torch.cat([1.0 - d_v, 1.0 - d_w], -1)
        out = out.to(act.dtype)
        if not info:
            return out
        return out, {"force": fq, "points": torch.stack([qx, qy], -1), "damping": torch.cat([d_v, d_w], -1)}

    def __call__(self, data: Mapping | TensorDictBase, action_key: str | None = None) -> dict[str, torch.Tensor]:
        """Damp a dict / TensorDict of raw keys: the command from ``action_key`` (default
        ``user_action`` if present, else ``action``), the readings from ``self.sensor_key``
        (``sonar`` [..., 11] or ``lidar`` [..., n]) and ``velocity``. Returns ``{"action": damped
        command, "dlaff_force": [..., 4], "dlaff_damping": [..., 2]}`` (see :meth:`damp`)."""
        key = action_key or ("user_action" if "user_action" in data.keys() else "action")
        for k in (key, self.sensor_key, "velocity"):
            if k not in data.keys():
                raise KeyError(f"DLAFF needs key {k!r}; got {sorted(map(str, data.keys()))}")
        out, info = self.damp(data[key], data[self.sensor_key], data["velocity"], action_key=key, info=True)
        return {"action": out, "dlaff_force": info["force"], "dlaff_damping": info["damping"]}

    def __repr__(self) -> str:
        return (f"DLAFF(sensor_key={self.sensor_key!r}, n_readings={self.n_readings}, "
                f"inner=({self.inner_a:.3f}, {self.inner_b:.3f}), outer=({self.outer_a:.3f}, {self.outer_b:.3f}), "
                f"config={asdict(self.config)})")


class DLAFFModule(TensorDictModuleBase):
    """TensorDict wrapper of :class:`DLAFF` for a policy pipeline (e.g. after a user model).

    Reads ``action_key`` (None: ``user_action`` if the TensorDict has it, else ``action``), the
    sensor key and ``velocity``; writes the damped command to ``action`` (and, with
    ``write_info``, ``dlaff_force`` [..., 4] and ``dlaff_damping`` [..., 2]).
    """

    def __init__(self, dlaff: DLAFF, action_key: str | None = None, write_info: bool = False):
        super().__init__()
        self.dlaff = dlaff
        self.action_key = action_key
        self.write_info = write_info
        self.in_keys = [action_key or "action", dlaff.sensor_key, "velocity"]
        self.out_keys = ["action"] + (["dlaff_force", "dlaff_damping"] if write_info else [])

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        res = self.dlaff(tensordict, self.action_key)
        tensordict.set("action", res["action"])
        if self.write_info:
            tensordict.set("dlaff_force", res["dlaff_force"])
            tensordict.set("dlaff_damping", res["dlaff_damping"])
        return tensordict


def build_dlaff(baseline: Mapping, robot: Mapping | RobotParams | None = None,
                range_sensors: Mapping | None = None) -> DLAFF:
    """Build from the Hydra configs: ``cfg.baseline`` (``conf/baseline/dlaff_*.yaml``),
    ``cfg.robot`` and ``cfg.sensors.range_sensors``; the baseline's ``sensor_key`` must name one
    of the range sensors (``dlaff_lidar`` needs ``sensors=lidar``)."""
    baseline = dict(baseline)
    key = baseline.get("sensor_key", "sonar")
    robot = robot if isinstance(robot, RobotParams) else RobotParams.from_mapping(dict(robot or {}))
    if range_sensors is None:
        return DLAFF.from_sensor(key, baseline.get("dlaff"), robot, key)
    sensors = dict(range_sensors)
    if key not in sensors:
        raise ValueError(f"baseline {baseline.get('name', 'dlaff')!r} reads range sensor {key!r}, "
                         f"but the sensors config has {sorted(sensors)} (use sensors={key})")
    cfg = sensors[key]
    cfg = cfg if isinstance(cfg, RangeSensorConfig) else RangeSensorConfig.from_mapping(dict(cfg))
    dl = baseline.get("dlaff")
    return DLAFF(build_layout(key, cfg, robot), dict(dl) if dl is not None else None, robot, key)
