"""Procedurally generated obstacles and goals of the shared-control arena (Sec. 4.5.1, Fig. 4.2).

Obstacles of random shape (box or cylinder) and size are placed at random inside the arena area,
at least ``boundary_margin`` from its edge and ``min_gap`` apart (a chair-sized passage between
any two), by rejection sampling. Goals are sampled in the free space, ``goal_min_distance`` apart.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .builder import add_compound
from .robot import RobotParams
from .world import Box, Cylinder, ProceduralSpec, World


@dataclass
class ArenaLayout:
    boxes: list[Box]
    cylinders: list[Cylinder]
    discs: np.ndarray  # (n, 3): x, y, bounding radius of every obstacle, for free-space tests

    def clearance(self, x: float, y: float) -> float:
        """Distance from (x, y) to the nearest obstacle's bounding circle (inf when none)."""
        if len(self.discs) == 0:
            return math.inf
        return float(np.min(np.hypot(self.discs[:, 0] - x, self.discs[:, 1] - y) - self.discs[:, 2]))


def sample_arena(spec: ProceduralSpec, world: World, robot: RobotParams, rng: np.random.Generator, max_tries: int = 2000) -> ArenaLayout:
    x0, y0, x1, y1 = spec.area
    m = spec.boundary_margin
    boxes, cylinders, discs = [], [], []
    tries = 0
    while len(discs) < spec.n_obstacles and tries < max_tries:
        tries += 1
        shape = spec.shapes[int(rng.integers(len(spec.shapes)))]
        size = rng.uniform(*spec.size_range)
        if shape == "box":
            sx, sy = size, rng.uniform(*spec.size_range)
            radius = math.hypot(sx, sy) / 2
        else:
            radius = size / 2
        x = rng.uniform(x0 + m + radius, x1 - m - radius) if x1 - x0 > 2 * (m + radius) else None
        y = rng.uniform(y0 + m + radius, y1 - m - radius) if y1 - y0 > 2 * (m + radius) else None
        if x is None or y is None:
            continue
        if any(math.hypot(x - d[0], y - d[1]) - d[2] - radius < spec.min_gap for d in discs):
            continue
        discs.append((x, y, radius))
        if shape == "box":
            boxes.append(Box((x, y), (sx, sy, spec.height), float(rng.uniform(0, math.pi))))
        else:
            cylinders.append(Cylinder((x, y), radius, spec.height))
    if len(discs) < spec.n_obstacles:
        raise RuntimeError(
            f"could place only {len(discs)} of {spec.n_obstacles} obstacles in {spec.area} with min_gap "
            f"{spec.min_gap}; lower n_obstacles or min_gap"
        )
    return ArenaLayout(boxes, cylinders, np.asarray(discs, float).reshape(-1, 3))


def build_arena_obstacles(client: int, layout: ArenaLayout) -> list[int]:
    return add_compound(client, layout.boxes, layout.cylinders)


def sample_free_point(spec: ProceduralSpec, layout: ArenaLayout, clearance: float, rng: np.random.Generator, avoid=(), min_distance: float = 0.0, max_tries: int = 500):
    """A point of the arena area at least ``clearance`` from every obstacle and the boundary,
    and ``min_distance`` from every point in ``avoid``."""
    x0, y0, x1, y1 = spec.area
    for _ in range(max_tries):
        x = rng.uniform(x0 + clearance, x1 - clearance)
        y = rng.uniform(y0 + clearance, y1 - clearance)
        if layout.clearance(x, y) < clearance:
            continue
        if any(math.hypot(x - a[0], y - a[1]) < min_distance for a in avoid):
            continue
        return (float(x), float(y))
    raise RuntimeError("no free point found in the arena; the obstacles are too dense")
