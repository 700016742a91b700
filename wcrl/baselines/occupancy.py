"""A 2-D occupancy grid rasterised from a world file (the map of the DWA / A* baseline, Sec. 3.5.2).

The thesis's DWA and TEB baselines run on a laser-SLAM map of the Gazebo world with AMCL
localisation. Here the map is built directly from the world file's static geometry instead: it is
the map SLAM would converge to, without mapping noise. What counts as *solid at chassis height*
follows the physics world (:func:`wcrl.sim.builder.build_world`):

- every wall (as the box :func:`wcrl.sim.builder.wall_box` gives it, corners overlapping), door jamb,
  lift wall, box, desk leg and cylinder whose underside lies below the chassis top
  (``ground_clearance + height`` = 0.58 m for the default chair) is an obstacle; a desk top
  (underside 0.71 m) is not: the chair drives under it (WST task 11);
- ramps and platforms are *drivable*: they enter a floor-height map, and a cell next to a height
  step larger than ``step_height`` (0.04 m; the 10 % ramp rises 0.005 m per 5 cm cell) is an
  obstacle: the side of a ramp or the edge of a platform is a drop, not a passage;
- arena obstacles (the procedural layout of Fig. 4.2) are added when an
  :class:`~wcrl.sim.procedural.ArenaLayout` is given; everything outside ``world.bounds`` is
  occupied.

A cell is occupied when the obstacle overlaps the cell's square (for the axis-aligned walls of the
shipped worlds, drawn on a 5 cm raster, the grid is exact). :attr:`OccupancyGrid.clearance` is the
distance (m) from each free cell's centre to the nearest occupied cell's edge (an exact Euclidean
distance transform between cell centres minus half a cell, capped at ``max_distance``);
:meth:`OccupancyGrid.inflated` marks every cell closer than a radius (the chassis radius) to an
obstacle, the configuration space of a disc-shaped robot.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..sim.robot import RobotParams
from ..sim.world import Box, Cylinder, World

__all__ = ["OccupancyGrid", "occupancy_grid", "distance_transform"]


def distance_transform(occupied: np.ndarray, max_cells: int | None = None) -> np.ndarray:
    """Euclidean distance (in cells) from every cell centre to the nearest occupied cell centre.

    Exact, in two passes: the 1-D distance along each column (a forward and a backward scan over
    the rows, vectorised over the columns), then the minimum of ``dx^2 + g^2`` over the column
    offsets ``|dx| <= max_cells``; distances above ``max_cells`` are returned as ``max_cells``
    (exact below it: the nearest cell of a point at distance d lies within d columns). The
    outside of the grid counts as occupied. Occupied cells get 0.
    """
    occ = np.asarray(occupied, dtype=bool)
    ny, nx = occ.shape
    if max_cells is None:
        max_cells = max(ny, nx)
    max_cells = int(max_cells)
    big = float(max_cells + 1)
    # pass 1: vertical distance, the outside (row -1 and row ny) occupied
    g = np.empty((ny, nx), dtype=np.float64)
    prev = np.zeros(nx)
    for i in range(ny):
        prev = np.where(occ[i], 0.0, prev + 1.0)
        g[i] = prev
    prev = np.zeros(nx)
    for i in range(ny - 1, -1, -1):
        prev = np.where(occ[i], 0.0, prev + 1.0)
        g[i] = np.minimum(g[i], prev)
    np.minimum(g, big, out=g)
    # pass 2: along the rows; the outside columns are occupied (distance |dx| to the border)
    g2 = g * g
    d2 = g2.copy()
    cols = np.arange(nx)
    edge = np.minimum(cols + 1, nx - cols).astype(np.float64)
    d2 = np.minimum(d2, (edge * edge)[None, :])
    for dx in range(1, min(max_cells, nx - 1) + 1):
        c = float(dx * dx)
        np.minimum(d2[:, dx:], g2[:, :-dx] + c, out=d2[:, dx:])
        np.minimum(d2[:, :-dx], g2[:, dx:] + c, out=d2[:, :-dx])
    return np.minimum(np.sqrt(d2), float(max_cells))


@dataclass(eq=False)
class OccupancyGrid:
    """A boolean grid over the plane: ``occupied[row, col]``, row along y, col along x.

    Cell (row i, col j) covers ``[x0 + j res, x0 + (j+1) res) x [y0 + i res, y0 + (i+1) res)``.
    """

    occupied: np.ndarray
    resolution: float
    origin: tuple[float, float]
    height: np.ndarray | None = None  #: floor height (m) of each cell: 0, ramps, platforms
    max_distance: float = 3.0  #: clearance cap (m)
    source: str = ""
    _clearance: np.ndarray | None = field(default=None, repr=False)

    # ------------------------------------------------------------------ geometry
    @property
    def shape(self) -> tuple[int, int]:
        return self.occupied.shape

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) of the grid."""
        ny, nx = self.shape
        x0, y0 = self.origin
        return (x0, y0, x0 + nx * self.resolution, y0 + ny * self.resolution)

    def world_to_cell(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """(row, col) of the cells containing the points (may lie outside the grid)."""
        x0, y0 = self.origin
        col = np.floor((np.asarray(x, dtype=float) - x0) / self.resolution).astype(np.int64)
        row = np.floor((np.asarray(y, dtype=float) - y0) / self.resolution).astype(np.int64)
        return row, col

    def cell_to_world(self, row, col) -> tuple[np.ndarray, np.ndarray]:
        """World (x, y) of cell centres."""
        x0, y0 = self.origin
        return (x0 + (np.asarray(col) + 0.5) * self.resolution, y0 + (np.asarray(row) + 0.5) * self.resolution)

    def in_grid(self, row, col) -> np.ndarray:
        ny, nx = self.shape
        row, col = np.asarray(row), np.asarray(col)
        return (row >= 0) & (row < ny) & (col >= 0) & (col < nx)

    def is_occupied(self, x, y) -> np.ndarray:
        """Occupancy at world points; outside the grid is occupied."""
        row, col = self.world_to_cell(x, y)
        inside = self.in_grid(row, col)
        out = np.ones(np.shape(row), dtype=bool)
        out[inside] = self.occupied[row[inside], col[inside]]
        return out

    # ------------------------------------------------------------------ distances
    @property
    def clearance(self) -> np.ndarray:
        """Distance (m) from each cell centre to the nearest occupied cell's edge: 0 on obstacles,
        ``dist_between_centres - resolution / 2`` elsewhere, capped at ``max_distance``."""
        if self._clearance is None:
            cap = int(math.ceil(self.max_distance / self.resolution)) + 1
            d = distance_transform(self.occupied, cap) * self.resolution
            c = np.where(self.occupied, 0.0, np.maximum(d - self.resolution / 2, 0.0))
            self._clearance = np.minimum(c, self.max_distance)
        return self._clearance

    def clearance_at(self, x, y) -> np.ndarray:
        """Clearance (m) at world points, bilinearly interpolated between cell centres (0 outside)."""
        c = self.clearance
        ny, nx = c.shape
        x0, y0 = self.origin
        fx = (np.asarray(x, dtype=float) - x0) / self.resolution - 0.5
        fy = (np.asarray(y, dtype=float) - y0) / self.resolution - 0.5
        j0 = np.floor(fx).astype(np.int64)
        i0 = np.floor(fy).astype(np.int64)
        tx, ty = fx - j0, fy - i0
        inside = (fx >= -0.5) & (fx <= nx - 0.5) & (fy >= -0.5) & (fy <= ny - 0.5)
        j0c, i0c = np.clip(j0, 0, nx - 1), np.clip(i0, 0, ny - 1)
        j1c, i1c = np.clip(j0 + 1, 0, nx - 1), np.clip(i0 + 1, 0, ny - 1)
        v = (c[i0c, j0c] * (1 - tx) * (1 - ty) + c[i0c, j1c] * tx * (1 - ty)
             + c[i1c, j0c] * (1 - tx) * ty + c[i1c, j1c] * tx * ty)
        # a point inside an occupied cell has clearance 0, whatever its neighbours say
        row, col = np.floor(fy + 0.5).astype(np.int64), np.floor(fx + 0.5).astype(np.int64)
        rowc, colc = np.clip(row, 0, ny - 1), np.clip(col, 0, nx - 1)
        v = np.where(self.occupied[rowc, colc], 0.0, v)
        return np.where(inside, v, 0.0)

    def inflated(self, radius: float) -> "OccupancyGrid":
        """A grid whose cells closer than ``radius`` (m) to an obstacle are occupied too
        (configuration space of a disc of that radius)."""
        if radius < 0:
            raise ValueError(f"inflation radius must be >= 0, got {radius}")
        if radius > self.max_distance:
            raise ValueError(f"inflation radius {radius} m exceeds the clearance cap max_distance={self.max_distance} m")
        occ = self.occupied | (self.clearance < radius - 1e-9)
        return replace(self, occupied=occ, _clearance=None, source=f"{self.source} inflated {radius:.3f} m")

    def free_fraction(self) -> float:
        return float(1.0 - self.occupied.mean())


# ---------------------------------------------------------------------------------------------
# rasterisation


def _rect_mask(grid_x: np.ndarray, grid_y: np.ndarray, center, hx: float, hy: float, yaw: float, pad: float) -> np.ndarray:
    """Cells (given by their centres) whose square overlaps a rotated rectangle: centre within the
    rectangle grown by ``pad`` (half a cell) in its own axes (exact when axis-aligned)."""
    c, s = math.cos(yaw), math.sin(yaw)
    dx, dy = grid_x - center[0], grid_y - center[1]
    lx, ly = c * dx + s * dy, -s * dx + c * dy
    # for a rotated rectangle, grow by the cell's half-diagonal projected on the rectangle's axes
    px = pad * (abs(c) + abs(s))
    return (np.abs(lx) < hx + px - 1e-9) & (np.abs(ly) < hy + px - 1e-9)


class _Raster:
    def __init__(self, bounds, resolution: float):
        x0, y0, x1, y1 = bounds
        self.res = float(resolution)
        self.origin = (float(x0), float(y0))
        self.nx = int(math.ceil((x1 - x0) / self.res - 1e-9))
        self.ny = int(math.ceil((y1 - y0) / self.res - 1e-9))
        self.occ = np.zeros((self.ny, self.nx), dtype=bool)
        self.height = np.zeros((self.ny, self.nx), dtype=np.float64)

    def window(self, xmin, ymin, xmax, ymax):
        """Row/col slices covering a world box (clipped) and the cell centres in it."""
        x0, y0 = self.origin
        j0 = max(0, int(math.floor((xmin - x0) / self.res)) - 1)
        j1 = min(self.nx, int(math.ceil((xmax - x0) / self.res)) + 1)
        i0 = max(0, int(math.floor((ymin - y0) / self.res)) - 1)
        i1 = min(self.ny, int(math.ceil((ymax - y0) / self.res)) + 1)
        if j0 >= j1 or i0 >= i1:
            return None
        xs = x0 + (np.arange(j0, j1) + 0.5) * self.res
        ys = y0 + (np.arange(i0, i1) + 0.5) * self.res
        gx, gy = np.meshgrid(xs, ys)
        return (slice(i0, i1), slice(j0, j1)), gx, gy

    def rect(self, center, sx: float, sy: float, yaw: float):
        r = 0.5 * math.hypot(sx, sy) + self.res
        w = self.window(center[0] - r, center[1] - r, center[0] + r, center[1] + r)
        if w is None:
            return None, None
        sl, gx, gy = w
        return sl, _rect_mask(gx, gy, center, sx / 2, sy / 2, yaw, self.res / 2)

    def add_box(self, box: Box):
        sl, m = self.rect(box.center, box.size[0], box.size[1], box.yaw)
        if sl is not None:
            self.occ[sl] |= m

    def add_cylinder(self, cyl: Cylinder):
        r = cyl.radius + self.res
        w = self.window(cyl.center[0] - r, cyl.center[1] - r, cyl.center[0] + r, cyl.center[1] + r)
        if w is None:
            return
        sl, gx, gy = w
        # the cell square overlaps the disc when its centre is within radius + half a cell (per axis)
        dx = np.maximum(np.abs(gx - cyl.center[0]) - self.res / 2, 0.0)
        dy = np.maximum(np.abs(gy - cyl.center[1]) - self.res / 2, 0.0)
        self.occ[sl] |= np.hypot(dx, dy) < cyl.radius - 1e-9

    def add_height_rect(self, center, sx, sy, yaw, z_of):
        """Raise the floor-height map over a rectangle whose cell *centres* lie inside it."""
        r = 0.5 * math.hypot(sx, sy) + self.res
        w = self.window(center[0] - r, center[1] - r, center[0] + r, center[1] + r)
        if w is None:
            return
        sl, gx, gy = w
        m = _rect_mask(gx, gy, center, sx / 2, sy / 2, yaw, 0.0)
        z = z_of(gx, gy)
        h = self.height[sl]
        h[m] = np.maximum(h[m], z[m])


def occupancy_grid(world: World, resolution: float = 0.05, *, robot: RobotParams | None = None, arena=None,
                   step_height: float = 0.04, max_distance: float = 3.0) -> OccupancyGrid:
    """Rasterise ``world``'s static geometry (and an optional arena layout) into an :class:`OccupancyGrid`
    covering ``world.bounds`` (see the module docstring for what is solid)."""
    from ..sim.builder import wall_box

    if not (isinstance(resolution, (int, float)) and resolution > 0):
        raise ValueError(f"grid resolution must be > 0 m, got {resolution!r}")
    robot = robot or RobotParams()
    chassis_top = robot.ground_clearance + robot.height
    ras = _Raster(world.bounds, resolution)
    boxes = [wall_box(w) for w in world.walls] + list(world.boxes)
    cylinders = list(world.cylinders)
    if arena is not None:
        boxes += list(arena.boxes)
        cylinders += list(arena.cylinders)
    for b in boxes:
        if b.kind == "platform":
            ras.add_height_rect(b.center, b.size[0], b.size[1], b.yaw, lambda gx, gy, h=b.size[2]: np.full(gx.shape, h))
        elif b.z < chassis_top:
            ras.add_box(b)
    for c in cylinders:
        ras.add_cylinder(c)
    for r in world.ramps:
        (ax, ay), (bx, by) = r.start, r.end
        length = r.length
        ux, uy = (bx - ax) / length, (by - ay) / length

        def z_of(gx, gy, r=r, ax=ax, ay=ay, ux=ux, uy=uy, length=length):
            t = np.clip(((gx - ax) * ux + (gy - ay) * uy) / length, 0.0, 1.0)
            return r.z_from + t * (r.z_to - r.z_from)

        ras.add_height_rect(((ax + bx) / 2, (ay + by) / 2), length, r.width, math.atan2(uy, ux), z_of)
    # height steps between free neighbours: both cells are obstacles (a drop or a kerb)
    occ, h = ras.occ, ras.height
    step = np.zeros_like(occ)
    for a, b in (((slice(None), slice(1, None)), (slice(None), slice(None, -1))),
                 ((slice(1, None), slice(None)), (slice(None, -1), slice(None)))):
        jump = (np.abs(h[a] - h[b]) > step_height) & ~occ[a] & ~occ[b]
        step[a] |= jump
        step[b] |= jump
    occ |= step
    return OccupancyGrid(occupied=occ, resolution=float(resolution), origin=ras.origin, height=h,
                         max_distance=float(max_distance), source=f"{world.name} @ {resolution} m")
