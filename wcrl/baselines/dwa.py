"""The Dynamic Window Approach on an A* global plan: the DWA baseline of Table 3.4 (Sec. 3.5.2).

Fox, Burgard and Thrun (1997), "The dynamic window approach to collision avoidance" (the
thesis's Algorithm 1), for the differential-drive chair, following an A* plan
(:mod:`wcrl.baselines.astar`) over the occupancy grid of the world (:mod:`wcrl.baselines.occupancy`,
standing in for the thesis's laser-SLAM map).

**Localisation.** The thesis localises with AMCL on the map. Here the planner reads the
simulator's ground-truth pose (``true_pose``): *perfect localisation*, an upper bound on what
AMCL gives. Obstacles come from the map only (the static world), not from the sonars, as in a
``move_base`` set-up whose costmap is the static map.

**One decision** (:meth:`DWA.decide`), at every control step (0.05 s):

1. *Search space.* Velocities (v, w) within the chair's limits (``RobotParams.max_linear_speed``,
   ``max_angular_speed``, times ``v_min``..``v_max`` and ``w_max`` in normalised units; by
   default no reversing: the chair has no rear sensing and the thesis's planners drive forward)
   and inside the *dynamic window*: reachable from the current velocity within one period
   ``T`` under the acceleration limits (``max_linear_accel``, ``max_angular_accel``):
   ``v in [v_a - a T, v_a + a T]``, ``w in [w_a - alpha T, w_a + alpha T]``, sampled on a
   ``v_samples`` x ``w_samples`` lattice (plus v = 0 and w = 0 when they lie in the window, and
   the braking step along the current arc, :meth:`DWA.brake`).
   The current velocity is the odometry (``velocity_source: measured``, as ``move_base`` does) or
   the last command (``command``; measured on wst_train with a 1 m lookahead: the chair stops
   7 cm off-centre in the Sc.1 turning bay and cannot turn round, the drive lagging the command).
2. *Rollout.* Each (v, w) is held over ``sim_time`` seconds (circular arcs, Fox's assumption),
   sampled every ``sim_dt``; at each sample the chair's rectangular footprint (``length`` x
   ``width``, ``rear_overhang`` behind the axle, perimeter points every ``footprint_spacing``)
   is looked up in the map's clearance field. A footprint closer than ``safety_margin`` to an
   obstacle is a collision (the task's crash threshold is 5 cm from the chassis; the margin
   covers it and the map's resolution).
3. *Admissible velocities* (Fox's V_a): the chair must be able to stop before the first
   collision on the arc: braking both velocities together at ``brake_fraction`` of the limits
   takes ``T_b = max(|v|/a, |w|/alpha) / brake_fraction`` and covers the arc up to ``T_b / 2``, so
   (v, w) is admissible when the first collision (interpolated between rollout samples) is later
   than ``T + reaction_time + T_b / 2``. The reaction time and the braking fraction are measured
   needs, not decoration: the simulated drive lags its command by about 0.05-0.1 s when braking
   (odometry 0.33 m/s for a 0.26 m/s command), and with Fox's bare ``T + T_b / 2`` the chair
   ran out of admissible velocities in the Sc.2 vestibule and braked into the wall.
4. *Objective* G = heading_weight * heading + dist_weight * dist + velocity_weight * velocity
   (+ clearance_weight * clearance + path_weight * path, both 0 by default), each term in [0, 1]:

   - heading: ``1 - |angle to target| / pi`` at the pose reached by holding (v, w) for
     ``heading_time`` (1 s), the target being the point ``lookahead`` metres ahead of the chair's
     projection on the A* path (the subgoal once it is closer). Fox's definition (the pose after
     T at (v, w) and then braking, ``heading_time: null``) is available but fails with this
     chair's window: at T = 0.05 s the window holds at most +-0.1 rad/s around the current turn
     rate, the pose after T + braking hardly depends on w, so a chair at rest facing away from
     the target never starts turning (measured: it stops at the Sc.1 corridor corner);
   - dist: the time to the footprint's first collision on the map along the arc, over the
     horizon ``sim_time`` (1 when the arc is free). Fox's dist is the *distance* along the arc;
     measured over a finite horizon, the distance form scores a creeping arc that meets the
     door frame after 1.4 s (0.06 m) far below standing still (free), and the chair stopped 1 m
     before the lift door of Sc.2; the time form is continuous in v;
   - velocity: ``v / v_max``;
   - clearance (optional, the ROS planners' obstacle cost): the smallest footprint clearance
     along the arc minus ``safety_margin``, over ``clearance_cap``. Off by default: as a minimum
     over the arc it makes the chair stop in front of every door (measured at the Sc.2 start,
     1 m before the 90 cm door: standing still beats any advance);
   - path (optional, after the ROS base_local_planner's path term): ``1 - (d_end - d_now) /
     path_scale`` (clipped), d the distance to the A* plan at the arc's end and now: arcs that
     leave the plan lose. Relative on purpose: with the absolute distance, standing still (the
     arc's end on the plan's first point) beat creeping forward 2.5 cm off the grid path, and the
     chair never left the Sc.2 start.

   Fixed scalings replace Fox's per-window normalisation (which magnifies meaningless
   differences in a tight window). The best admissible (v, w) is sent, normalised to [-1, 1]
   (the env's action). With no admissible velocity the chair brakes along its current arc
   (both velocities scaled down together, so the arc the admissibility test checked is kept).

:class:`DWAPlanner` is the driver: same interface as :class:`~wcrl.drivers.PathFollower`
(``reset()``, ``act(pose, front_ranges=None) -> action``), plus the keyword arguments ``velocity``
(odometry) and ``subgoal_index`` (from the env). It plans A* from the current pose to the current
subgoal on the map inflated by ``plan_inflation`` (default: half the chair's width plus the
safety margin: the inscribed disc, as in a ROS costmap; the full rectangular footprint is checked
by the local planner), replans when the subgoal changes or the chair strays ``replan_deviation``
from the plan, and follows it with :class:`DWA`.

TEB (timed elastic band) is not implemented: it has no Python reference implementation, and an
approximation would not deserve the name.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from ..options import dataclass_from_mapping
from ..sim.robot import RobotParams
from ..sim.world import World
from .astar import NoPathError, Plan, astar
from .occupancy import OccupancyGrid, occupancy_grid

__all__ = ["DWAConfig", "DWA", "DWAPlanner", "DWADecision", "footprint_points", "build_dwa_planner"]


@dataclass
class DWAConfig:
    """DWA and global-plan parameters (mirrored, with the same defaults, in ``conf/baseline/dwa.yaml``).

    Velocities are normalised (fractions of the chair's limits), lengths in metres, times in s.
    """

    # --- map and global plan
    resolution: float = 0.05  #: occupancy-grid cell size (m)
    step_height: float = 0.04  #: floor-height step that is an obstacle (ramp sides, platform edges)
    plan_inflation: float | None = None  #: A* inflation radius; None: width / 2 + safety_margin
    plan_obstacle_cost: float = 3.0  #: A* distance-to-obstacle penalty weight (0: shortest path)
    plan_cost_radius: float = 0.8  #: clearance beyond which the A* penalty vanishes (m)
    snap_radius: float = 0.5  #: a blocked start / goal moves to the nearest free cell this close
    replan_deviation: float = 0.6  #: replan when the chair is this far from the plan (m)
    # --- dynamic window
    window_period: float | None = None  #: T (s); None: the control period
    v_samples: int = 7
    w_samples: int = 15
    v_min: float = 0.0  #: normalised; < 0 allows reversing
    v_max: float = 1.0
    w_max: float = 1.0
    velocity_source: str = "measured"  #: measured (odometry) | command (last command)
    # --- rollout and collision
    sim_time: float = 1.5  #: rollout horizon (s)
    sim_dt: float = 0.1  #: rollout sample period (s)
    safety_margin: float = 0.08  #: footprint clearance below which a pose is a collision (m)
    reaction_time: float = 0.1  #: added to T in the admissibility test (the drive's lag behind the command, s)
    brake_fraction: float = 0.8  #: braking assumed at this fraction of the acceleration limits
    footprint_spacing: float = 0.05  #: perimeter sample spacing (m)
    # --- objective
    lookahead: float = 0.6  #: heading target distance ahead on the plan (m)
    heading_time: float | None = 1.0  #: heading evaluated after holding (v, w) this long (s); None: Fox's T + T_b / 2
    heading_weight: float = 1.0
    dist_weight: float = 0.2  #: Fox's dist: free arc length before the first collision
    velocity_weight: float = 0.2
    clearance_weight: float = 0.0  #: smallest footprint clearance along the arc (ROS's occdist)
    path_weight: float = 0.0
    clearance_cap: float = 0.4  #: clearance (beyond the margin) that scores 1 (m)
    path_scale: float = 0.5  #: distance from the plan that scores 0 on the path term (m)

    @classmethod
    def from_mapping(cls, cfg: Mapping[str, Any] | None) -> "DWAConfig":
        out = dataclass_from_mapping(cls, dict(cfg or {}), "dwa")
        out.validate()
        return out

    def validate(self) -> None:
        pos = ["resolution", "step_height", "plan_cost_radius", "sim_time", "sim_dt", "footprint_spacing",
               "lookahead", "clearance_cap", "path_scale", "v_max", "w_max"]
        for name in pos:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"dwa.{name} must be a positive number, got {v!r}")
        nonneg = ["plan_obstacle_cost", "snap_radius", "replan_deviation", "safety_margin", "reaction_time", "heading_weight",
                  "dist_weight", "clearance_weight", "velocity_weight", "path_weight"]
        for name in nonneg:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"dwa.{name} must be a number >= 0, got {v!r}")
        for name in ("plan_inflation", "window_period", "heading_time"):
            v = getattr(self, name)
            if v is not None and not (isinstance(v, (int, float)) and v > 0):
                raise ValueError(f"dwa.{name} must be null or > 0, got {v!r}")
        if not -1.0 <= self.v_min < self.v_max <= 1.0:
            raise ValueError(f"dwa needs -1 <= v_min < v_max <= 1, got v_min={self.v_min}, v_max={self.v_max}")
        if self.w_max > 1.0:
            raise ValueError(f"dwa.w_max is normalised (<= 1), got {self.w_max}")
        for name in ("v_samples", "w_samples"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 2:
                raise ValueError(f"dwa.{name} must be an integer >= 2, got {v!r}")
        if self.velocity_source not in ("command", "measured"):
            raise ValueError(f"dwa.velocity_source must be 'command' or 'measured', got {self.velocity_source!r}")
        if not 0 < self.brake_fraction <= 1:
            raise ValueError(f"dwa.brake_fraction must lie in (0, 1], got {self.brake_fraction}")
        if self.sim_dt > self.sim_time:
            raise ValueError("dwa.sim_dt must not exceed dwa.sim_time")


def footprint_points(robot: RobotParams, spacing: float = 0.05) -> np.ndarray:
    """(P, 2) points on the perimeter of the chassis rectangle, base frame (axle midpoint), at most
    ``spacing`` apart, corners included."""
    x0, x1 = -robot.rear_overhang, robot.length - robot.rear_overhang
    y0, y1 = -robot.width / 2, robot.width / 2
    corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)]
    pts = []
    for (ax, ay), (bx, by) in zip(corners[:-1], corners[1:]):
        n = max(1, int(math.ceil(math.hypot(bx - ax, by - ay) / spacing)))
        t = np.arange(n) / n
        pts.append(np.stack([ax + t * (bx - ax), ay + t * (by - ay)], axis=1))
    return np.concatenate(pts, axis=0)


@dataclass
class DWADecision:
    v: float  #: chosen linear velocity (m/s)
    w: float  #: chosen angular velocity (rad/s)
    action: np.ndarray  #: normalised (v, w)
    admissible: int  #: admissible samples
    samples: int
    target: tuple[float, float]
    score: float
    clearance: float  #: footprint clearance at the current pose (m)


def _distance_to_polyline(px: np.ndarray, py: np.ndarray, path: np.ndarray) -> np.ndarray:
    """Distance from each point to a polyline (M, 2) (to its single point when M = 1)."""
    if len(path) == 1:
        return np.hypot(px - path[0, 0], py - path[0, 1])
    a, b = path[:-1], path[1:]
    ab = b - a
    L2 = np.maximum((ab ** 2).sum(axis=1), 1e-12)
    t = np.clip(((px[:, None] - a[None, :, 0]) * ab[None, :, 0] + (py[:, None] - a[None, :, 1]) * ab[None, :, 1]) / L2, 0.0, 1.0)
    qx, qy = a[None, :, 0] + t * ab[None, :, 0], a[None, :, 1] + t * ab[None, :, 1]
    return np.hypot(qx - px[:, None], qy - py[:, None]).min(axis=1)


class DWA:
    """The local planner (one decision per call); see the module docstring."""

    def __init__(self, grid: OccupancyGrid, robot: RobotParams | None = None, config: DWAConfig | Mapping | None = None,
                 control_period: float = 0.05):
        self.grid = grid
        self.robot = robot or RobotParams()
        self.cfg = config if isinstance(config, DWAConfig) else DWAConfig.from_mapping(config)
        self.cfg.validate()
        self.period = float(self.cfg.window_period or control_period)
        r, c = self.robot, self.cfg
        self.v_lo, self.v_hi = c.v_min * r.max_linear_speed, c.v_max * r.max_linear_speed
        self.w_hi = c.w_max * r.max_angular_speed
        self.footprint = footprint_points(self.robot, c.footprint_spacing)
        # clearance field padded with a ring of zeros (outside the map = obstacle), flattened
        cl = np.pad(grid.clearance, 1)
        self._cl_flat = cl.ravel()
        self._cl_shape = cl.shape
        self.times = np.arange(1, int(round(c.sim_time / c.sim_dt)) + 1) * c.sim_dt  # (K,)

    # ------------------------------------------------------------------ helpers
    def window(self, v: float, w: float) -> tuple[np.ndarray, np.ndarray]:
        """The (v, w) samples of the dynamic window around the current velocity (flattened)."""
        r, c, T = self.robot, self.cfg, self.period
        lo_v, hi_v = max(self.v_lo, v - r.max_linear_accel * T), min(self.v_hi, v + r.max_linear_accel * T)
        lo_w, hi_w = max(-self.w_hi, w - r.max_angular_accel * T), min(self.w_hi, w + r.max_angular_accel * T)
        if lo_v > hi_v:  # current velocity outside the limits (e.g. pushed): clamp toward them
            lo_v = hi_v = min(max(v, self.v_lo), self.v_hi)
        if lo_w > hi_w:
            lo_w = hi_w = min(max(w, -self.w_hi), self.w_hi)
        vs = np.linspace(lo_v, hi_v, c.v_samples)
        ws = np.linspace(lo_w, hi_w, c.w_samples)
        if lo_v <= 0.0 <= hi_v:
            vs = np.unique(np.append(vs, 0.0))
        if lo_w <= 0.0 <= hi_w:
            ws = np.unique(np.append(ws, 0.0))
        V, W = np.meshgrid(vs, ws, indexing="ij")
        bv, bw = self.brake(v, w)  # braking along the current arc: keeps a safe choice in the window
        return np.append(V.ravel(), bv), np.append(W.ravel(), bw)

    def brake(self, v: float, w: float) -> tuple[float, float]:
        """One period of the hardest braking that keeps the arc's curvature: both velocities scaled
        by the same factor, as far as the slower of the two limits allows (the braking manoeuvre
        the admissibility test assumes)."""
        r, T = self.robot, self.period
        k = 1.0
        if abs(v) > 1e-12:
            k = min(k, r.max_linear_accel * T / abs(v))
        if abs(w) > 1e-12:
            k = min(k, r.max_angular_accel * T / abs(w))
        return v * (1.0 - k), w * (1.0 - k)

    @staticmethod
    def arcs(x: float, y: float, th: float, v: np.ndarray, w: np.ndarray, t: np.ndarray):
        """Poses after holding (v, w) for times t: arrays (N, len(t))."""
        v, w, t = v[:, None], w[:, None], np.asarray(t, dtype=float).reshape(1, -1) if np.ndim(t) <= 1 else t
        ang = th + w * t
        straight = np.abs(w) < 1e-6
        ws = np.where(straight, 1.0, w)
        xs = np.where(straight, x + v * t * math.cos(th), x + v / ws * (np.sin(ang) - math.sin(th)))
        ys = np.where(straight, y + v * t * math.sin(th), y - v / ws * (np.cos(ang) - math.cos(th)))
        return xs, ys, ang

    def clearance_at(self, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
        """Map clearance at points, bilinear between cell centres (the fast path of
        :meth:`OccupancyGrid.clearance_at`: 0 outside the map)."""
        g = self.grid
        ny, nx = self._cl_shape
        fx = (X - g.origin[0]) * (1.0 / g.resolution) + 0.5  # +1 for the pad, -0.5 for cell centres
        fy = (Y - g.origin[1]) * (1.0 / g.resolution) + 0.5
        np.clip(fx, 0.0, nx - 1.001, out=fx)
        np.clip(fy, 0.0, ny - 1.001, out=fy)
        j0 = fx.astype(np.int64)
        i0 = fy.astype(np.int64)
        tx = fx - j0
        ty = fy - i0
        k = i0 * nx + j0
        f = self._cl_flat
        c00, c01, c10, c11 = f[k], f[k + 1], f[k + nx], f[k + nx + 1]
        top = c00 + tx * (c01 - c00)
        bot = c10 + tx * (c11 - c10)
        return top + ty * (bot - top)

    def footprint_clearance(self, xs: np.ndarray, ys: np.ndarray, ths: np.ndarray) -> np.ndarray:
        """Smallest map clearance (m) of the footprint at each pose (any shape)."""
        px, py = self.footprint[:, 0], self.footprint[:, 1]
        c, s = np.cos(ths)[..., None], np.sin(ths)[..., None]
        X = xs[..., None] + c * px - s * py
        Y = ys[..., None] + s * px + c * py
        return self.clearance_at(X, Y).min(axis=-1)

    # ------------------------------------------------------------------ decision
    def decide(self, pose: Sequence[float], velocity: Sequence[float], target: Sequence[float],
               path: np.ndarray | None = None) -> DWADecision:
        """The best admissible (v, w) for the chair at ``pose`` (x, y, yaw) moving at ``velocity``
        (v m/s, w rad/s), heading for ``target`` (x, y); ``path`` (M, 2) for the optional path term."""
        r, c, T = self.robot, self.cfg, self.period
        x, y, th = float(pose[0]), float(pose[1]), float(pose[2])
        V, W = self.window(float(velocity[0]), float(velocity[1]))
        n = V.size
        xs, ys, ths = self.arcs(x, y, th, V, W, self.times)
        clr = self.footprint_clearance(xs, ys, ths)  # (N, K)
        c0 = float(self.footprint_clearance(np.array([x]), np.array([y]), np.array([th]))[0])
        # already inside the margin (pushed, or a tight door): forbid only getting closer
        margin = min(c.safety_margin, max(c0 - 1e-3, 0.0))
        hit = clr < margin
        anyhit = hit.any(axis=1)
        k = np.argmax(hit, axis=1)
        # first collision time, linearly interpolated between the rollout samples (t = 0: c0)
        prev_t = np.where(k > 0, self.times[np.maximum(k - 1, 0)], 0.0)
        prev_c = np.where(k > 0, clr[np.arange(n), np.maximum(k - 1, 0)], c0)
        cur_c = clr[np.arange(n), k]
        frac = np.clip((prev_c - margin) / np.maximum(prev_c - cur_c, 1e-9), 0.0, 1.0)
        first = np.where(anyhit, prev_t + frac * (self.times[k] - prev_t), np.inf)
        t_brake = np.maximum(np.abs(V) / (c.brake_fraction * r.max_linear_accel),
                             np.abs(W) / (c.brake_fraction * r.max_angular_accel))
        admissible = first > T + c.reaction_time + t_brake / 2
        # heading at the pose after holding (v, w) for heading_time, or (Fox) after T and braking
        th_t = (T + t_brake / 2)[:, None] if c.heading_time is None else np.full((n, 1), float(c.heading_time))
        hx, hy, hth = self.arcs(x, y, th, V, W, th_t)
        hx, hy, hth = hx[:, 0], hy[:, 0], hth[:, 0]
        err = np.arctan2(target[1] - hy, target[0] - hx) - hth
        err = np.abs(np.arctan2(np.sin(err), np.cos(err)))
        heading = 1.0 - err / math.pi
        # dist: time to the first collision over the horizon (1: free over the whole horizon)
        dist_term = np.clip(np.where(np.isfinite(first), first, self.times[-1]) / self.times[-1], 0.0, 1.0)
        vel_term = np.clip(V / max(self.v_hi, 1e-9), -1.0, 1.0)
        score = c.heading_weight * heading + c.dist_weight * dist_term + c.velocity_weight * vel_term
        if c.clearance_weight > 0:
            score = score + c.clearance_weight * np.clip((clr.min(axis=1) - c.safety_margin) / c.clearance_cap, 0.0, 1.0)
        if c.path_weight > 0 and path is not None and len(path):
            path = np.asarray(path, dtype=float)
            d_end = _distance_to_polyline(xs[:, -1], ys[:, -1], path)
            d_now = _distance_to_polyline(np.array([x]), np.array([y]), path)[0]
            score = score + c.path_weight * (1.0 - np.clip((d_end - d_now) / c.path_scale, 0.0, 1.0))
        n_adm = int(admissible.sum())
        if n_adm == 0:
            # no admissible velocity: brake along the current arc
            v, w = self.brake(float(velocity[0]), float(velocity[1]))
            best_score = -math.inf
        else:
            masked = np.where(admissible, score, -np.inf)
            k = int(np.argmax(masked))
            v, w, best_score = float(V[k]), float(W[k]), float(score[k])
        action = np.array([v / r.max_linear_speed, w / r.max_angular_speed], dtype=np.float64).clip(-1.0, 1.0)
        return DWADecision(v=v, w=w, action=action, admissible=n_adm, samples=n, target=(float(target[0]), float(target[1])),
                           score=best_score, clearance=c0)


class DWAPlanner:
    """Driver: A* to the current subgoal on the inflated map + :class:`DWA` along the plan.

    Args:
        world: the :class:`~wcrl.sim.world.World` (its static geometry is the map).
        subgoals: the scenario's subgoals in order (e.g. ``world.scenario("sc1").subgoals``).
        config: :class:`DWAConfig` or a mapping of its fields (``cfg.baseline.dwa``).
        robot: :class:`RobotParams` (footprint, velocity and acceleration limits).
        control_period: the env's control period (the default dynamic-window period T).
        goal_radius: subgoal radius used when ``act`` is not told the env's ``subgoal_index``.
        grid: a prebuilt (uninflated) :class:`OccupancyGrid`; default: built from ``world``.
    """

    def __init__(self, world: World, subgoals: Sequence[Sequence[float]], config: DWAConfig | Mapping | None = None,
                 robot: RobotParams | None = None, *, control_period: float = 0.05, goal_radius: float | None = None,
                 grid: OccupancyGrid | None = None, arena=None):
        self.world = world
        self.robot = robot or RobotParams()
        self.cfg = config if isinstance(config, DWAConfig) else DWAConfig.from_mapping(config)
        self.cfg.validate()
        self.grid = grid or occupancy_grid(world, self.cfg.resolution, robot=self.robot, arena=arena,
                                           step_height=self.cfg.step_height)
        infl = self.cfg.plan_inflation if self.cfg.plan_inflation is not None else self.robot.width / 2 + self.cfg.safety_margin
        self.plan_inflation = float(infl)
        self.plan_grid = self.grid.inflated(self.plan_inflation)
        self.dwa = DWA(self.grid, self.robot, self.cfg, control_period)
        self.goal_radius = float(goal_radius if goal_radius is not None else world.goal_radius)
        self.subgoals = [tuple(map(float, g)) for g in subgoals]
        if not self.subgoals:
            raise ValueError("DWAPlanner needs at least one subgoal")
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self, subgoals: Sequence[Sequence[float]] | None = None) -> None:
        if subgoals is not None:
            self.subgoals = [tuple(map(float, g)) for g in subgoals]
        self.index = 0
        self.plan: Plan | None = None
        self._planned_for = -1
        self._s = None  # cumulative arc length of the plan
        self._progress = 0  # index of the plan segment the chair projects onto
        self._cmd = np.zeros(2)  # last command (m/s, rad/s)
        self.last: DWADecision | None = None
        self.plans: list[dict] = []  # one entry per A* call: subgoal, length, time, ok / error
        self.plan_failures = 0

    @property
    def current_goal(self) -> tuple[float, float]:
        return self.subgoals[min(self.index, len(self.subgoals) - 1)]

    # ------------------------------------------------------------------ global plan
    def replan(self, x: float, y: float) -> None:
        goal = self.current_goal
        t0 = time.perf_counter()
        try:
            plan = astar(self.plan_grid, (x, y), goal, obstacle_cost=self.cfg.plan_obstacle_cost,
                         cost_radius=self.cfg.plan_cost_radius, clearance_map=self.grid, snap_radius=self.cfg.snap_radius)
            self.plans.append({"subgoal": self.index, "ok": True, "length_m": plan.length, "expanded": plan.expanded,
                               "time_ms": 1e3 * (time.perf_counter() - t0)})
        except NoPathError as exc:
            # no plan from here (the axle deep inside the inflated band): head straight for the goal
            self.plan_failures += 1
            self.plans.append({"subgoal": self.index, "ok": False, "error": str(exc), "time_ms": 1e3 * (time.perf_counter() - t0)})
            pts = np.array([[x, y], goal], dtype=float)
            plan = Plan(path=pts, length=float(math.dist((x, y), goal)), cost=math.nan, expanded=0, cells=np.empty((0, 2), int))
        self.plan = plan
        self._planned_for = self.index
        seg = np.hypot(*np.diff(plan.path, axis=0).T) if len(plan.path) > 1 else np.zeros(0)
        self._s = np.concatenate([[0.0], np.cumsum(seg)])
        self._progress = 0

    def _project(self, x: float, y: float) -> tuple[float, float]:
        """(arc length of the chair's projection on the plan, distance to the plan); the search
        runs forward from the last projection over a few metres, so progress is monotonic."""
        p, s = self.plan.path, self._s
        if len(p) == 1:
            return 0.0, math.dist((x, y), p[0])
        i0 = self._progress
        i1 = int(np.searchsorted(s, s[i0] + 3.0)) + 1
        i1 = min(max(i1, i0 + 2), len(p))
        a, b = p[i0:i1 - 1], p[i0 + 1:i1]
        ab = b - a
        L2 = np.maximum((ab ** 2).sum(axis=1), 1e-12)
        t = np.clip(((x - a[:, 0]) * ab[:, 0] + (y - a[:, 1]) * ab[:, 1]) / L2, 0.0, 1.0)
        qx, qy = a[:, 0] + t * ab[:, 0], a[:, 1] + t * ab[:, 1]
        d = np.hypot(qx - x, qy - y)
        k = int(np.argmin(d))
        self._progress = i0 + k
        return float(s[i0 + k] + t[k] * math.sqrt(L2[k])), float(d[k])

    def _point_at(self, s_query: float) -> tuple[float, float]:
        p, s = self.plan.path, self._s
        if s_query >= s[-1] or len(p) == 1:
            return float(p[-1][0]), float(p[-1][1])
        j = int(np.searchsorted(s, s_query, side="right")) - 1
        seg = s[j + 1] - s[j]
        f = 0.0 if seg <= 0 else (s_query - s[j]) / seg
        return float(p[j][0] + f * (p[j + 1][0] - p[j][0])), float(p[j][1] + f * (p[j + 1][1] - p[j][1]))

    # ------------------------------------------------------------------ driver interface
    def act(self, pose, front_ranges=None, *, velocity=None, subgoal_index: int | None = None) -> np.ndarray:
        """Normalised action (v, w) in [-1, 1] for the chair at ``pose`` (x, y, yaw: the true pose,
        i.e. perfect localisation). ``velocity``: measured (v, w) (used with
        ``velocity_source: measured``); ``subgoal_index``: the env's current subgoal (else the
        planner advances when within ``goal_radius``). ``front_ranges`` is ignored (the map is
        the only obstacle source)."""
        x, y, th = float(pose[0]), float(pose[1]), float(pose[2])
        if subgoal_index is not None:
            self.index = int(subgoal_index)
        else:
            while self.index < len(self.subgoals) - 1 and math.dist((x, y), self.subgoals[self.index]) < self.goal_radius:
                self.index += 1
        if self.plan is None or self._planned_for != self.index:
            self.replan(x, y)
        s_here, dev = self._project(x, y)
        if dev > self.cfg.replan_deviation:
            self.replan(x, y)
            s_here, dev = self._project(x, y)
        target = self._point_at(s_here + self.cfg.lookahead)
        vel = self._cmd if (self.cfg.velocity_source == "command" or velocity is None) else np.asarray(velocity, float)
        local = None
        if self.cfg.path_weight > 0:  # the plan from the chair's projection to a little beyond the horizon
            j1 = int(np.searchsorted(self._s, s_here + self.cfg.lookahead + 1.0)) + 1
            local = self.plan.path[self._progress:max(j1, self._progress + 2)]
        dec = self.dwa.decide((x, y, th), vel, target, local)
        self._cmd = np.array([dec.v, dec.w])
        self.last = dec
        return dec.action.copy()


def build_dwa_planner(baseline: Mapping, world: World, subgoals, robot: Mapping | RobotParams | None = None,
                      control_period: float = 0.05, **kwargs) -> DWAPlanner:
    """Build from the Hydra configs: ``cfg.baseline`` (``conf/baseline/dwa.yaml``) and ``cfg.robot``."""
    baseline = dict(baseline)
    robot = robot if isinstance(robot, RobotParams) else RobotParams.from_mapping(dict(robot or {}))
    dwa = baseline.get("dwa")
    return DWAPlanner(world, subgoals, dict(dwa) if dwa is not None else None, robot, control_period=control_period, **kwargs)
