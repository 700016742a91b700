"""A scripted driver: pure pursuit along a scenario's reference path.

Used by the main job (``python -m wcrl.drive``) to drive the chair through a world and by the
tests (the centred path through the 90 cm door). It reads the ground-truth pose (``true_pose``),
so it is a privileged demo driver, not a baseline of the thesis (DWA and the others come with the
baselines issue). Rules:

- progress along the path is monotonic (paths that come back on themselves, like Sc.1's ramp
  round trip, are followed in order);
- the target is the path point ``lookahead`` metres ahead; at a sharp corner (> ``corner_deg``)
  the corner itself is the target until the chair is within ``corner_tolerance`` of it;
- heading error above ``turn_in_place_deg``: turn in place (with ``turn_done_deg``: until the error
  is below that); otherwise v = cruise * cos(error), w = k_w * error, both slowed when the front
  sonars read less than ``slow_range``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..geometry import wrap_angle


@dataclass
class PathFollower:
    path: list[tuple[float, float]]
    lookahead: float = 0.6
    cruise: float = 0.6  # fraction of v_max
    k_w: float = 1.5
    turn_in_place_deg: float = 50.0
    corner_deg: float = 100.0
    corner_tolerance: float = 0.15
    slow_range: float = 0.35
    # once turning in place, keep turning until the heading error is below this (hysteresis: a 180-degree
    # turn in a tight room ends facing the way out instead of arcing off as soon as the error is below
    # turn_in_place_deg); None: stop turning in place at turn_in_place_deg (the default, as before)
    turn_done_deg: float | None = None

    def __post_init__(self):
        self.path = [tuple(map(float, p)) for p in self.path]
        self.reset()

    def reset(self) -> None:
        self._seg = 0  # index of the current segment's start vertex
        self._turning = False  # turning in place (turn_done_deg hysteresis)

    def start_at(self, s: float) -> None:
        """Begin following at arc length ``s`` of the path (a chair started part-way along it, e.g.
        at a training start): the current segment is the one that holds ``s``."""
        self.reset()
        for i, (a, b) in enumerate(zip(self.path[:-1], self.path[1:])):
            seg = math.dist(a, b)
            if s <= seg or i == len(self.path) - 2:
                self._seg = i
                return
            s -= seg

    def _is_corner(self, i: int) -> bool:
        if i <= 0 or i >= len(self.path) - 1:
            return False
        a, b, c = self.path[i - 1], self.path[i], self.path[i + 1]
        h1 = math.atan2(b[1] - a[1], b[0] - a[0])
        h2 = math.atan2(c[1] - b[1], c[0] - b[0])
        return abs(wrap_angle(h2 - h1)) > math.radians(self.corner_deg)

    def _advance(self, x: float, y: float) -> None:
        """Move to the next segment once the chair projects past the current segment's end
        (or, at a sharp corner, once it is within ``corner_tolerance`` of the corner)."""
        while self._seg < len(self.path) - 2:
            a, b = self.path[self._seg], self.path[self._seg + 1]
            if self._is_corner(self._seg + 1):
                if math.dist((x, y), b) > self.corner_tolerance:
                    return
            else:
                ux, uy = b[0] - a[0], b[1] - a[1]
                seg2 = ux * ux + uy * uy
                if seg2 > 0 and ((x - a[0]) * ux + (y - a[1]) * uy) / seg2 < 1.0:
                    return
            self._seg += 1

    def _target(self, x: float, y: float) -> tuple[float, float]:
        if len(self.path) == 1:
            return self.path[0]
        i = self._seg
        nxt = self.path[i + 1]
        if self._is_corner(i + 1):
            return nxt
        # walk the lookahead distance from the projection point, stopping at corners
        a = self.path[i]
        ux, uy = nxt[0] - a[0], nxt[1] - a[1]
        seg = math.hypot(ux, uy) or 1.0
        t = max(0.0, min(1.0, ((x - a[0]) * ux + (y - a[1]) * uy) / (seg * seg)))
        px, py = a[0] + t * ux, a[1] + t * uy
        remaining = self.lookahead
        j = i + 1
        cur = (px, py)
        while True:
            d = math.dist(cur, self.path[j])
            if d >= remaining or j == len(self.path) - 1 or self._is_corner(j):
                if d >= remaining:
                    f = remaining / d
                    return (cur[0] + f * (self.path[j][0] - cur[0]), cur[1] + f * (self.path[j][1] - cur[1]))
                return self.path[j]
            remaining -= d
            cur = self.path[j]
            j += 1

    def act(self, pose, front_ranges=None) -> np.ndarray:
        """Action (v, w) in [-1, 1] for the chair at ``pose`` (x, y, yaw)."""
        x, y, yaw = float(pose[0]), float(pose[1]), float(pose[2])
        self._advance(x, y)
        tx, ty = self._target(x, y)
        err = wrap_angle(math.atan2(ty - y, tx - x) - yaw)
        limit = self.turn_done_deg if self._turning and self.turn_done_deg is not None else self.turn_in_place_deg
        self._turning = abs(err) > math.radians(limit)
        if self._turning:
            return np.array([0.0, math.copysign(0.8, err)])
        v = self.cruise * max(0.0, math.cos(err))
        if front_ranges is not None and len(front_ranges) and min(front_ranges) < self.slow_range:
            v *= 0.4
        if math.dist((x, y), self.path[-1]) < 0.3:
            v = min(v, 0.3)
        return np.array([v, float(np.clip(self.k_w * err, -1.0, 1.0))])


def front_slice(range_key: str) -> slice:
    """The readings the follower slows on (``front_ranges`` of :meth:`PathFollower.act`): the five sonars
    on the front edge (the first five of ``wcrl.sim.sensors``' default layout), or every beam of the
    front LiDAR."""
    return slice(0, 5) if range_key == "sonar" else slice(None)


class RandomDriver:
    """Uniform random actions in [-1, 1]^2 from its own generator."""

    def __init__(self, seed: int = 0):
        self.rng = np.random.default_rng(seed)

    def reset(self) -> None:
        pass

    def act(self, pose=None, front_ranges=None) -> np.ndarray:
        return self.rng.uniform(-1.0, 1.0, size=2)
