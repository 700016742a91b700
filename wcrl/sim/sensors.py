"""Range sensors as fans of rays: the 11 sonars (Sec. 3.4.1) and the front LiDAR (Sec. 3.5.2).

A sonar (SRF08-like) reads the nearest echo inside a 50-degree cone up to 3 m. It is modelled by
``rays_per_cone`` rays spread evenly over the cone (``rows`` > 1 adds vertical layers), the
reading being the minimum hit distance. The LiDAR is one ray per beam over 180 degrees, mounted
just beyond the footrests. All rays of all sensors are cast in one ``rayTestBatch`` call.

Ray end points are precomputed once in the chassis frame (see :mod:`wcrl.sim.robot`); the
simulator casts them relative to the chassis body (``rayTestBatch``'s ``parentObjectUniqueId``),
so no per-step transform is computed in Python.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from ..options import dataclass_from_mapping
from .robot import RobotParams

# Default sonar layout (docs/thesis_notes.md §1: front fully covered, both sides, no rear): five sonars on
# the front edge at 0, +-30, +-60 degrees and three on each side facing outwards, spread along the
# chassis. Each entry: (x, y, yaw_deg) in the chassis frame, x measured from the drive axle.
# Filled in from the robot geometry by :func:`default_sonar_layout`.


def default_sonar_layout(robot: RobotParams) -> list[tuple[float, float, float]]:
    front = robot.length - robot.rear_overhang
    half_w = robot.width / 2
    layout = [
        (front, 0.0, 0.0),
        (front, 0.12, 30.0),
        (front, -0.12, -30.0),
        (front - 0.03, 0.26, 60.0),
        (front - 0.03, -0.26, -60.0),
    ]
    for x in (front - 0.25, 0.25, -robot.rear_overhang + 0.1):
        layout += [(x, half_w, 90.0), (x, -half_w, -90.0)]
    return layout


@dataclass
class RangeSensorConfig:
    """One range sensor group (all sonars, or the LiDAR).

    ``kind`` is ``sonar`` (each mount is a cone of ``rays_per_cone`` rays, reading the nearest
    echo) or ``lidar`` (``n_beams`` single rays evenly over ``fov_deg``). Readings are clipped to
    [min_range, max_range]; ``noise_std`` (metres) adds Gaussian noise (Sec. 4.6.2).
    """

    kind: str = "sonar"
    mounts: Sequence[Sequence[float]] | None = None  # sonar: [[x, y, yaw_deg], ...]; None = default
    mount_height: float = 0.35  # ground to sensor, metres
    fov_deg: float = 50.0
    max_range: float = 3.0
    min_range: float = 0.03
    rays_per_cone: int = 7
    rows: int = 1
    row_spread_deg: float = 10.0  # vertical half-angle covered by the rows when rows > 1
    n_beams: int = 91  # lidar only
    lidar_mount: Sequence[float] | None = None  # lidar [x, y, yaw_deg]; None = front centre + 5 cm
    noise_std: float = 0.0

    @classmethod
    def from_mapping(cls, cfg: Mapping[str, Any]) -> "RangeSensorConfig":
        out = dataclass_from_mapping(cls, cfg, "range-sensor")
        if out.kind not in ("sonar", "lidar"):
            raise ValueError(f"unknown range sensor kind {out.kind!r}; expected 'sonar' or 'lidar'")
        for name in ("max_range", "fov_deg", "mount_height"):
            if not getattr(out, name) > 0:
                raise ValueError(f"range sensor {name} must be > 0")
        if not 0 <= out.min_range < out.max_range:
            raise ValueError("range sensor needs 0 <= min_range < max_range")
        if out.rays_per_cone < 1 or out.rows < 1 or out.n_beams < 1:
            raise ValueError("rays_per_cone, rows and n_beams must be >= 1")
        if out.noise_std < 0:
            raise ValueError("noise_std must be >= 0")
        return out


@dataclass
class RayLayout:
    """Precomputed rays of one sensor group in the chassis frame."""

    name: str
    config: RangeSensorConfig
    origins: np.ndarray  # (n_rays, 3)
    ends: np.ndarray  # (n_rays, 3)
    n_readings: int
    rays_per_reading: int
    mounts: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (n_readings, 3): x, y, yaw (rad)

    @property
    def n_rays(self) -> int:
        return self.origins.shape[0]

    def reduce(self, fractions: np.ndarray) -> np.ndarray:
        """Hit fractions of this group's rays -> one range per reading (nearest echo per cone)."""
        ranges = fractions.reshape(self.n_readings, self.rays_per_reading).min(axis=1) * self.config.max_range
        return ranges


def build_layout(name: str, cfg: RangeSensorConfig, robot: RobotParams) -> RayLayout:
    z = cfg.mount_height - robot.wheel_radius  # chassis frame is at wheel-centre height
    if cfg.kind == "sonar":
        mounts = [tuple(m) for m in (cfg.mounts if cfg.mounts is not None else default_sonar_layout(robot))]
        for m in mounts:
            if len(m) != 3:
                raise ValueError(f"sonar mount {list(m)} must be [x, y, yaw_deg]")
        half = math.radians(cfg.fov_deg) / 2
        h_angles = np.linspace(-half, half, cfg.rays_per_cone) if cfg.rays_per_cone > 1 else np.zeros(1)
        v_angles = (
            np.linspace(-math.radians(cfg.row_spread_deg), math.radians(cfg.row_spread_deg), cfg.rows)
            if cfg.rows > 1 else np.zeros(1)
        )
        per = len(h_angles) * len(v_angles)
    else:
        m = tuple(cfg.lidar_mount) if cfg.lidar_mount is not None else (robot.length - robot.rear_overhang + 0.05, 0.0, 0.0)
        mounts = [m]
        half = math.radians(cfg.fov_deg) / 2
        h_angles = np.linspace(-half, half, cfg.n_beams)
        v_angles = np.zeros(1)
        per = 1
    origins, ends, mount_arr = [], [], []
    for x, y, yaw_deg in mounts:
        yaw = math.radians(yaw_deg)
        for h in h_angles:
            for v in v_angles:
                d = np.array([math.cos(yaw + h) * math.cos(v), math.sin(yaw + h) * math.cos(v), math.sin(v)])
                origins.append([x, y, z])
                ends.append(np.array([x, y, z]) + cfg.max_range * d)
        if cfg.kind == "sonar":
            mount_arr.append([x, y, yaw])
    if cfg.kind == "lidar":
        x, y, yaw_deg = mounts[0]
        mount_arr = [[x, y, math.radians(yaw_deg) + h] for h in h_angles]
    n_readings = len(mounts) if cfg.kind == "sonar" else cfg.n_beams
    return RayLayout(name, cfg, np.asarray(origins, float), np.asarray(ends, float), n_readings, per, np.asarray(mount_arr, float))
