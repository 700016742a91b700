"""A* global planning on an :class:`~wcrl.baselines.occupancy.OccupancyGrid` (the global plan of the
DWA baseline, Sec. 3.5.2).

8-connected moves (a diagonal move only when both cells it cuts past are free: no squeezing
between two obstacles touching at a corner), octile-distance heuristic (admissible and consistent
for this move set, so the path is optimal), and an optional distance-to-obstacle penalty: each
move costs ``length * (1 + obstacle_cost * max(0, 1 - clearance / cost_radius) ** 2)``, with the
clearance of the cell entered taken from the *uninflated* map when one is given. The penalty keeps
the path off the walls (centred in corridors and doors), as the inflation cost decay of a ROS
costmap does; with ``obstacle_cost = 0`` the path is the shortest one on the grid.

The search runs on the grid it is given, normally the map inflated by the chassis radius (the
configuration space of a disc). A start or goal on an occupied cell (the chair's axle inside
the inflated band, near a wall) is moved to the nearest free cell within ``snap_radius``; the
returned path still begins and ends at the exact requested points. When no path exists,
:class:`NoPathError` says why (start or goal blocked, or the goal unreachable from the start).
"""
from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np

from .occupancy import OccupancyGrid

__all__ = ["NoPathError", "Plan", "astar", "octile_distance"]

_SQRT2 = math.sqrt(2.0)


class NoPathError(ValueError):
    """A* found no path; the message names the start, the goal and the reason."""


@dataclass
class Plan:
    path: np.ndarray  #: (N, 2) world-frame waypoints, from the start point to the goal point
    length: float  #: metres along ``path``
    cost: float  #: search cost (metres, penalty included) between the snapped start and goal cells
    expanded: int  #: cells expanded by the search
    cells: np.ndarray  #: (M, 2) (row, col) of the grid path


def octile_distance(dr: int, dc: int) -> float:
    """Shortest 8-connected distance (in cells) over an empty grid."""
    a, b = abs(dr), abs(dc)
    return max(a, b) + (_SQRT2 - 1.0) * min(a, b)


def _snap(free: np.ndarray, row: int, col: int, radius_cells: int) -> tuple[int, int] | None:
    ny, nx = free.shape
    if 0 <= row < ny and 0 <= col < nx and free[row, col]:
        return row, col
    r0, r1 = max(0, row - radius_cells), min(ny, row + radius_cells + 1)
    c0, c1 = max(0, col - radius_cells), min(nx, col + radius_cells + 1)
    if r0 >= r1 or c0 >= c1:
        return None
    sub = free[r0:r1, c0:c1]
    if not sub.any():
        return None
    rr, cc = np.nonzero(sub)
    d2 = (rr + r0 - row) ** 2 + (cc + c0 - col) ** 2
    k = int(np.argmin(d2))
    if d2[k] > radius_cells * radius_cells:
        return None
    return int(rr[k] + r0), int(cc[k] + c0)


def astar(grid: OccupancyGrid, start, goal, *, obstacle_cost: float = 0.0, cost_radius: float = 0.5,
          clearance_map: OccupancyGrid | None = None, snap_radius: float = 0.3) -> Plan:
    """Plan from ``start`` (x, y) to ``goal`` (x, y) over the free cells of ``grid``.

    ``clearance_map``: the grid whose :attr:`~OccupancyGrid.clearance` drives the penalty (default:
    ``grid`` itself); give the uninflated map when ``grid`` is the inflated one. Raises
    :class:`NoPathError` when the start or goal has no free cell within ``snap_radius`` or the
    goal cannot be reached.
    """
    if obstacle_cost < 0 or cost_radius <= 0:
        raise ValueError(f"need obstacle_cost >= 0 and cost_radius > 0, got {obstacle_cost}, {cost_radius}")
    sx, sy = float(start[0]), float(start[1])
    gx, gy = float(goal[0]), float(goal[1])
    free = ~grid.occupied
    ny, nx = free.shape
    rad = max(0, int(math.ceil(snap_radius / grid.resolution)))
    (sr,), (sc,) = grid.world_to_cell([sx], [sy])
    (gr,), (gc,) = grid.world_to_cell([gx], [gy])
    s = _snap(free, int(sr), int(sc), rad)
    if s is None:
        raise NoPathError(f"A* on {grid.source or 'grid'}: start ({sx:.2f}, {sy:.2f}) is blocked "
                          f"(no free cell within {snap_radius} m)")
    g = _snap(free, int(gr), int(gc), rad)
    if g is None:
        raise NoPathError(f"A* on {grid.source or 'grid'}: goal ({gx:.2f}, {gy:.2f}) is blocked "
                          f"(no free cell within {snap_radius} m)")
    if obstacle_cost > 0:
        c = (clearance_map or grid).clearance
        pen = 1.0 + obstacle_cost * np.clip(1.0 - c / cost_radius, 0.0, None) ** 2
    else:
        pen = np.ones((ny, nx))
    pen_flat = pen.ravel().tolist()
    free_flat = free.ravel().tolist()
    start_i, goal_i = s[0] * nx + s[1], g[0] * nx + g[1]
    g_row, g_col = g
    moves = [(-1, 0, 1.0), (1, 0, 1.0), (0, -1, 1.0), (0, 1, 1.0),
             (-1, -1, _SQRT2), (-1, 1, _SQRT2), (1, -1, _SQRT2), (1, 1, _SQRT2)]
    k = _SQRT2 - 1.0
    best = {start_i: 0.0}
    parent = {start_i: -1}
    closed = set()
    heap = [(octile_distance(s[0] - g_row, s[1] - g_col), 0.0, start_i)]
    expanded = 0
    while heap:
        f, cost, i = heapq.heappop(heap)
        if i in closed:
            continue
        if i == goal_i:
            break
        closed.add(i)
        expanded += 1
        r, cc = divmod(i, nx)
        for dr, dc, step in moves:
            r2, c2 = r + dr, cc + dc
            if r2 < 0 or r2 >= ny or c2 < 0 or c2 >= nx:
                continue
            j = r2 * nx + c2
            if not free_flat[j] or j in closed:
                continue
            if dr and dc and not (free_flat[r * nx + c2] and free_flat[r2 * nx + cc]):
                continue
            ncost = cost + step * pen_flat[j]
            if ncost < best.get(j, math.inf):
                best[j] = ncost
                parent[j] = i
                a, b = abs(r2 - g_row), abs(c2 - g_col)
                h = (a + k * b) if a >= b else (b + k * a)
                heapq.heappush(heap, (ncost + h, ncost, j))
    else:
        raise NoPathError(f"A* on {grid.source or 'grid'}: goal ({gx:.2f}, {gy:.2f}) is unreachable from "
                          f"start ({sx:.2f}, {sy:.2f}) ({expanded} cells explored)")
    chain = []
    i = goal_i
    while i != -1:
        chain.append(divmod(i, nx))
        i = parent[i]
    cells = np.asarray(chain[::-1], dtype=np.int64)
    xs, ys = grid.cell_to_world(cells[:, 0], cells[:, 1])
    pts = np.stack([xs, ys], axis=1)
    # exact end points: the requested start and goal replace the first and last cell centres;
    # a snapped end keeps its free cell as the first (last) waypoint after (before) the point
    inner = pts[1:-1] if len(pts) > 2 else np.empty((0, 2))
    head = [[sx, sy]] + ([pts[0].tolist()] if s != (int(sr), int(sc)) else [])
    tail = ([pts[-1].tolist()] if g != (int(gr), int(gc)) else []) + [[gx, gy]]
    path = np.concatenate([np.asarray(head), inner, np.asarray(tail)], axis=0)
    length = float(np.sum(np.hypot(*np.diff(path, axis=0).T))) if len(path) > 1 else 0.0
    return Plan(path=path, length=length, cost=float(best[goal_i]) * grid.resolution, expanded=expanded, cells=cells)
