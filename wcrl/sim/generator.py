"""Procedural training worlds (``world=procedural``): indoor layouts that cover what the WST track asks for.

The thesis trains on one fixed track (Sec. 3.5.1) and its policies generalise to an unseen env; ours
learnt the track by heart (docs/decisions.md, "Procedural worlds"). Generalisation comes from the
diversity of the training data, so this generator draws a new building per chair every
``regenerate_every`` episodes:

- a macro grid of ``rows x cols`` cells of ``cell_size`` metres, joined by a random spanning tree
  plus ``loop_p`` extra edges; a cell is a *room* (probability ``room_p``; a whole-cell *hall* with
  probability ``hall_p`` of those) or a *corridor junction*;
- corridors 1.0-2.0 m wide (``corridor_width``) between junctions, with 90-degree turns,
  T-junctions and dead ends (a junction with one edge, or a ``stub_p`` stub that ends short);
  a junction square is at least ``junction_min`` metres wide so the chair can turn in it;
- doorways of 0.9-1.2 m (``door_width``): where a corridor meets a room (in the room's end or side
  wall, depending on where the corridor arrives) and between neighbouring rooms;
- furniture in rooms and halls: tables to drive under (0.75 m top on four legs) or round (low
  tables), beds, pillars (``tables``, ``beds``, ``pillars`` as [min, max] counts), never closer
  than ``door_keepout`` metres to a doorway, and dropped when a piece cuts the free space apart;
- ramps of 5-10 % (``incline``) on straight corridor stretches: up, a platform, down
  (probability ``ramp_p`` per stretch), so the IMU's pitch matters as on the track;
- mirrored layouts (``mirror_p``: the whole building flipped left-right).

Geometry is carved out of a solid raster at ``resolution`` and the walls are the solid cells within
``wall_thickness`` of the free space, merged into axis-aligned boxes. A generated layout is
validated: every room and junction is reachable from every other one on the occupancy grid
(:func:`wcrl.baselines.occupancy.occupancy_grid`) inflated by the chair's half-width
(``inflate``); a layout that fails is drawn again. Episodes in it (:class:`GeneratedWorld`) start
at a random free pose with any heading and chain ``n_goals`` goals ``goal_distance`` metres apart,
each reachable from the start on that inflated grid (the connected component A* searches:
:func:`wcrl.baselines.astar.astar` finds a path exactly when the two cells share it).

Seeded: the same generator and seed give the same worlds (``scripts/render_worlds.py`` draws
examples into docs/worlds/).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields

import numpy as np

from .world import Box, Cylinder, Pose2D, Ramp, Scenario, World

__all__ = ["GeneratorConfig", "GeneratedWorld", "generate_world"]


def _pair(v, name: str, lo: float = 0.0) -> tuple[float, float]:
    try:
        a, b = (float(x) for x in v)
    except (TypeError, ValueError):
        raise ValueError(f"world.generator.{name} must be [min, max], got {v!r}") from None
    if not (math.isfinite(a) and math.isfinite(b) and lo <= a <= b):
        raise ValueError(f"world.generator.{name} must be finite with {lo} <= min <= max, got {v!r}")
    return a, b


@dataclass
class GeneratorConfig:
    """The generator's parameters (``conf/world/procedural.yaml``, ``world.generator``)."""

    rows: tuple[int, int] = (2, 3)  # macro-grid rows, drawn in [min, max]
    cols: tuple[int, int] = (2, 4)
    cell_size: float = 5.0  # m
    corridor_width: tuple[float, float] = (1.0, 2.0)
    junction_min: float = 1.5  # m: a corridor junction square is at least this wide
    door_width: tuple[float, float] = (0.9, 1.2)
    room_p: float = 0.45
    hall_p: float = 0.3  # of the rooms: a whole-cell open hall
    open_hall_p: float = 0.5  # a building gets one open hall of 2 x 2 cells (about 9 x 9 m, pillars only): open
                              # space beyond the sonars' 3 m range, which no other part of the generator makes
    open_hall_pillars: tuple[int, int] = (0, 1)  # per cell of the open hall
    loop_p: float = 0.15  # extra edges beyond the spanning tree
    stub_p: float = 0.25  # a junction gets a dead-end stub toward an unjoined neighbour
    ramp_p: float = 0.35  # a straight corridor stretch between two junctions gets a ramp
    side_room_p: float = 0.4  # or else a side room behind a doorway in its side wall
    incline: tuple[float, float] = (0.05, 0.10)
    tables: tuple[int, int] = (0, 2)
    beds: tuple[int, int] = (0, 1)
    pillars: tuple[int, int] = (0, 2)
    door_keepout: float = 1.3  # m: no furniture this close to a doorway's centre
    mirror_p: float = 0.5
    resolution: float = 0.05
    wall_thickness: float = 0.1
    wall_height: float = 1.0
    inflate: float = 0.34  # m: validation / goal grid inflation (chair half-width 0.32 + slack; a 0.9 m door stays open)
    n_goals: int = 3
    goal_distance: tuple[float, float] = (2.0, 8.0)
    goal_clearance: float = 0.45  # m: goals at least this far from any obstacle
    goal_radius: float = 0.5
    start_clearance: float = 0.95  # m: the start's axle this far from obstacles, so its turn in place (0.86 m sweep) fits
    max_path_ratio: float = 1.5  # a goal's A*-path length over its straight-line distance from the previous one, at most
    max_steps: int = 1500
    regenerate_every: int = 20  # episodes per chair between new worlds

    @classmethod
    def from_mapping(cls, cfg) -> "GeneratorConfig":
        cfg = dict(cfg or {})
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(cfg) - known)
        if unknown:
            raise ValueError(f"unknown world.generator option(s) {unknown}; known: {sorted(known)}")
        out = cls(**cfg)
        out.rows = tuple(int(v) for v in _pair(out.rows, "rows", 1))
        out.cols = tuple(int(v) for v in _pair(out.cols, "cols", 1))
        if max(out.rows) * max(out.cols) < 2:
            raise ValueError("world.generator needs at least 2 macro cells (rows x cols)")
        for name in ("corridor_width", "door_width", "incline", "goal_distance"):
            setattr(out, name, _pair(getattr(out, name), name))
        for name in ("tables", "beds", "pillars", "open_hall_pillars"):
            setattr(out, name, tuple(int(v) for v in _pair(getattr(out, name), name)))
        for name in ("room_p", "hall_p", "open_hall_p", "loop_p", "stub_p", "ramp_p", "side_room_p", "mirror_p"):
            p = float(getattr(out, name))
            if not 0.0 <= p <= 1.0:
                raise ValueError(f"world.generator.{name} must be a probability in [0, 1], got {p!r}")
        for name in ("cell_size", "junction_min", "door_keepout", "resolution", "wall_thickness", "wall_height",
                     "inflate", "goal_clearance", "goal_radius", "max_path_ratio", "start_clearance"):
            v = float(getattr(out, name))
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"world.generator.{name} must be a finite number > 0, got {v!r}")
        if out.corridor_width[1] + 1.0 > out.cell_size:
            raise ValueError(f"world.generator.cell_size {out.cell_size} m leaves no wall room for corridors "
                             f"up to {out.corridor_width[1]} m")
        if out.door_width[0] < 0.7:
            raise ValueError(f"world.generator.door_width {out.door_width}: the 0.64 m chair needs doors >= 0.7 m")
        if out.max_path_ratio < 1.0:
            raise ValueError(f"world.generator.max_path_ratio must be >= 1 (path over straight line), got {out.max_path_ratio!r}")
        for name in ("n_goals", "max_steps", "regenerate_every"):
            v = getattr(out, name)
            if not (isinstance(v, int) and v >= 1):
                raise ValueError(f"world.generator.{name} must be an integer >= 1, got {v!r}")
        return out

    def to_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}


# ------------------------------------------------------------------------------------------------
# layout on the macro grid


@dataclass
class _Cell:
    r: int
    c: int
    kind: str = "junction"  # junction | room | hall
    rect: tuple[float, float, float, float] = (0, 0, 0, 0)  # free area x0, y0, x1, y1 (rooms; junction square)
    width: float = 1.5  # junction square side
    doors: list = field(default_factory=list)  # (x, y) doorway centres
    open: bool = False  # a cell of the building's open hall (``open_hall_p``): furnished with pillars only


class _Raster:
    """Solid raster of the building; :meth:`carve` frees axis-aligned rectangles."""

    def __init__(self, width: float, height: float, res: float):
        self.res = res
        self.free = np.zeros((int(round(height / res)), int(round(width / res))), dtype=bool)

    def carve(self, x0, y0, x1, y1) -> None:
        r = self.res
        i0, i1 = max(0, int(round(min(y0, y1) / r))), int(round(max(y0, y1) / r))
        j0, j1 = max(0, int(round(min(x0, x1) / r))), int(round(max(x0, x1) / r))
        self.free[i0:i1, j0:j1] = True


def _neighbours(r, c, rows, cols):
    for dr, dc in ((0, 1), (1, 0), (0, -1), (-1, 0)):
        if 0 <= r + dr < rows and 0 <= c + dc < cols:
            yield r + dr, c + dc


def _spanning_edges(rows, cols, loop_p, rng) -> set:
    """A random spanning tree of the macro grid (randomised DFS) plus extra edges with ``loop_p``."""
    seen, edges = {(0, 0)}, set()
    stack = [(int(rng.integers(rows)), int(rng.integers(cols)))]
    seen = {stack[0]}
    while stack:
        cur = stack[-1]
        nxt = [n for n in _neighbours(*cur, rows, cols) if n not in seen]
        if not nxt:
            stack.pop()
            continue
        n = nxt[int(rng.integers(len(nxt)))]
        edges.add(frozenset((cur, n)))
        seen.add(n)
        stack.append(n)
    for r in range(rows):
        for c in range(cols):
            for n in _neighbours(r, c, rows, cols):
                e = frozenset(((r, c), n))
                if e not in edges and rng.random() < loop_p / 2:  # each pair is visited twice
                    edges.add(e)
    return edges


def _walls_from_raster(free: np.ndarray, res: float, thickness: float, height: float) -> list[Box]:
    """The solid cells within ``thickness`` of the free space, merged into boxes (row runs, then
    identical runs of consecutive rows)."""
    k = max(1, int(round(thickness / res)))
    ny, nx = free.shape
    pad = np.pad(free, k)
    near = np.zeros_like(pad)
    for di in range(-k, k + 1):
        for dj in range(-k, k + 1):
            near |= np.roll(np.roll(pad, di, 0), dj, 1)
    wall = (near & ~pad)[k:-k, k:-k]
    boxes: list[Box] = []
    active: dict[tuple[int, int], int] = {}

    def close(key, i_end):
        j0, j1 = key
        i0 = active.pop(key)
        boxes.append(Box(((j0 + j1) / 2 * res, (i0 + i_end) / 2 * res), ((j1 - j0) * res, (i_end - i0) * res, height), kind="wall"))

    for i in range(ny + 1):
        runs = set()
        if i < ny:
            row = np.concatenate([[False], wall[i], [False]]).astype(np.int8)
            d = np.diff(row)
            starts, ends = np.nonzero(d == 1)[0], np.nonzero(d == -1)[0]
            runs = set(zip(starts.tolist(), ends.tolist()))
        for key in [k_ for k_ in active if k_ not in runs]:
            close(key, i)
        for key in runs:
            if key not in active:
                active[key] = i
    return boxes


def _desk(center, size, yaw, height=0.75, leg=0.05) -> list[Box]:
    """A table on four legs (the world files' ``desks``): the chair drives under a 0.75 m top."""
    sx, sy = size
    top = 0.04
    out = [Box(center, (sx, sy, top), yaw, z=height - top, kind="desk")]
    cy, sn = math.cos(yaw), math.sin(yaw)
    for lx in (-1, 1):
        for ly in (-1, 1):
            ox, oy = lx * (sx / 2 - leg / 2), ly * (sy / 2 - leg / 2)
            out.append(Box((center[0] + cy * ox - sn * oy, center[1] + sn * ox + cy * oy), (leg, leg, height - top), yaw, kind="desk"))
    return out


def _furnish(cell: _Cell, cfg: GeneratorConfig, rng) -> tuple[list[Box], list[Cylinder], list[tuple]]:
    """Tables, beds and pillars in a room, away from its doorways; returns the pieces and their
    footprint discs (x, y, radius) for the overlap test."""
    x0, y0, x1, y1 = cell.rect
    boxes, cylinders, discs = [], [], []
    if cell.open:
        wanted = ["pillar"] * int(rng.integers(cfg.open_hall_pillars[0], cfg.open_hall_pillars[1] + 1))
    else:
        wanted = (["table"] * int(rng.integers(cfg.tables[0], cfg.tables[1] + 1))
                  + ["bed"] * int(rng.integers(cfg.beds[0], cfg.beds[1] + 1))
                  + ["pillar"] * int(rng.integers(cfg.pillars[0], cfg.pillars[1] + 1)))
    for kind in wanted:
        for _ in range(30):
            yaw = float(rng.choice([0.0, math.pi / 2]))
            if kind == "table":
                size = (float(rng.uniform(0.8, 1.4)), float(rng.uniform(0.6, 0.9)))
                radius = math.hypot(*size) / 2
            elif kind == "bed":
                size = (2.0, 0.9)
                radius = math.hypot(*size) / 2
            else:
                size = None
                radius = float(rng.uniform(0.12, 0.25))
            m = radius + 0.15
            if x1 - x0 <= 2 * m or y1 - y0 <= 2 * m:
                break
            x, y = float(rng.uniform(x0 + m, x1 - m)), float(rng.uniform(y0 + m, y1 - m))
            if any(math.hypot(x - dx, y - dy) < cfg.door_keepout + radius for dx, dy in cell.doors):
                continue
            if any(math.hypot(x - d[0], y - d[1]) < d[2] + radius + 0.9 for d in discs):  # a chair's passage between
                continue
            if kind == "table":
                if rng.random() < 0.6:
                    boxes += _desk((x, y), size, yaw)  # to drive under
                else:
                    boxes.append(Box((x, y), (*size, 0.5), yaw, kind="box"))  # a low table: round it
            elif kind == "bed":
                boxes.append(Box((x, y), (*size, 0.55), yaw, kind="box"))
            else:
                cylinders.append(Cylinder((x, y), radius, cfg.wall_height))
            discs.append((x, y, radius))
            break
    return boxes, cylinders, discs


HALL_MARGIN = 0.35  # m: a hall's free area stops this far inside its cell


def _layout(cfg: GeneratorConfig, rng) -> tuple[World, list[tuple[float, float]]]:
    """One building: the world and the free rectangles of its rooms and junctions (for validation)."""
    rows = int(rng.integers(cfg.rows[0], cfg.rows[1] + 1))
    cols = int(rng.integers(cfg.cols[0], cfg.cols[1] + 1))
    if rows * cols < 2:
        cols = 2
    S = cfg.cell_size
    W, H = cols * S, rows * S
    ras = _Raster(W, H, cfg.resolution)
    edges = _spanning_edges(rows, cols, cfg.loop_p, rng)
    open_block = set()
    if cfg.open_hall_p > 0 and rows >= 2 and cols >= 2 and rng.random() < cfg.open_hall_p:  # one open hall of 2 x 2 cells
        r0, c0 = int(rng.integers(rows - 1)), int(rng.integers(cols - 1))
        open_block = {(r0 + i, c0 + j) for i in (0, 1) for j in (0, 1)}
    cells = {}
    for r in range(rows):
        for c in range(cols):
            cell = _Cell(r, c)
            cx, cy = (c + 0.5) * S, (r + 0.5) * S
            cell.open = (r, c) in open_block  # an open-hall cell draws nothing: the others' draws stay as they were
            if cell.open or rng.random() < cfg.room_p:
                if cell.open or rng.random() < cfg.hall_p:
                    cell.kind, m = "hall", HALL_MARGIN
                    cell.rect = (c * S + m, r * S + m, (c + 1) * S - m, (r + 1) * S - m)
                else:
                    cell.kind = "room"
                    w, h = rng.uniform(0.6, 0.85, size=2) * S
                    ox, oy = rng.uniform(-1, 1, size=2) * (S - np.array([w, h]) - 0.7) / 2
                    cell.rect = (cx + ox - w / 2, cy + oy - h / 2, cx + ox + w / 2, cy + oy + h / 2)
                ras.carve(*cell.rect)
            else:
                cell.width = 0.0  # set by its corridors below
            cells[(r, c)] = cell
    if open_block:  # no walls between its four cells
        r0, c0 = min(open_block)
        ras.carve(c0 * S + HALL_MARGIN, r0 * S + HALL_MARGIN, (c0 + 2) * S - HALL_MARGIN, (r0 + 2) * S - HALL_MARGIN)
    # corridor widths per edge (between two junctions, or from a junction to a room's door)
    width_of = {e: float(rng.uniform(*cfg.corridor_width)) for e in sorted(edges, key=sorted)}
    for (r, c), cell in cells.items():
        if cell.kind == "junction":
            ws = [width_of[e] for e in edges if (r, c) in e]
            cell.width = max([cfg.junction_min] + ws)
            cx, cy = (c + 0.5) * S, (r + 0.5) * S
            cell.rect = (cx - cell.width / 2, cy - cell.width / 2, cx + cell.width / 2, cy + cell.width / 2)
            ras.carve(*cell.rect)
    ramps: list[Ramp] = []
    platforms: list[Box] = []
    for e in sorted(edges, key=lambda e: sorted(e)):
        (ra, ca), (rb, cb) = sorted(e)
        _edge(ras, cells[(ra, ca)], cells[(rb, cb)], ra == rb, width_of[e], cfg, rng, ramps, platforms)
    # dead-end stubs from junctions toward a neighbour they are not joined to
    for (r, c), cell in cells.items():
        if cell.kind != "junction" or rng.random() >= cfg.stub_p:
            continue
        free_dirs = [n for n in _neighbours(r, c, rows, cols) if frozenset(((r, c), n)) not in edges]
        if not free_dirs:
            continue
        nr, nc = free_dirs[int(rng.integers(len(free_dirs)))]
        w = float(rng.uniform(*cfg.corridor_width))
        cx, cy = (c + 0.5) * S, (r + 0.5) * S
        length = float(rng.uniform(1.5, S / 2 - 0.3))
        dx, dy = nc - c, nr - r
        end = (cx + dx * (cell.width / 2 + length), cy + dy * (cell.width / 2 + length))
        other = cells[(nr, nc)]
        x0, y0, x1, y1 = other.rect
        if x0 - 0.3 <= end[0] <= x1 + 0.3 and y0 - 0.3 <= end[1] <= y1 + 0.3:
            continue  # would run into the neighbour
        if dx:
            ras.carve(cx, cy - w / 2, end[0], cy + w / 2)
        else:
            ras.carve(cx - w / 2, cy, cx + w / 2, end[1])
    boxes: list[Box] = []
    cylinders: list[Cylinder] = []
    for cell in cells.values():
        if cell.kind != "junction":
            b, cy_, _ = _furnish(cell, cfg, rng)
            boxes += b
            cylinders += cy_
    walls = _walls_from_raster(ras.free, cfg.resolution, cfg.wall_thickness, cfg.wall_height)
    centres = [tuple(cell.rect) for cell in cells.values()]  # x0, y0, x1, y1
    mirror = rng.random() < cfg.mirror_p
    if mirror:
        walls, boxes, cylinders, ramps, platforms, centres = _mirror(W, walls, boxes, cylinders, ramps, platforms, centres)
    m = 0.5
    world = World(
        name="procedural", description=f"procedural building {rows}x{cols} cells{' (mirrored)' if mirror else ''}",
        bounds=(-m, -m, W + m, H + m), walls=(), boxes=tuple(walls + platforms + boxes), cylinders=tuple(cylinders),
        ramps=tuple(ramps), scenarios=(Scenario("procedural", Pose2D(*_mid(centres[0]), 0.0), (), (_mid(centres[0]),), (), True),),
        goal_radius=cfg.goal_radius, max_steps=cfg.max_steps, source="<generated>",
    )
    return world, centres


def _edge(ras: _Raster, a: _Cell, b: _Cell, horizontal: bool, w: float, cfg: GeneratorConfig, rng, ramps, platforms) -> None:
    """Join cell ``a`` to cell ``b`` (b east of a when ``horizontal``, else north of it): a corridor of
    width ``w`` from a junction, with a doorway in a room's wall where it arrives (the corridor's end
    wall); between two rooms a doorway passage, or an open join for two halls; on a stretch between
    two junctions a ramp (``ramp_p``) or a side room behind a doorway in the corridor's side wall
    (``side_room_p``)."""
    t = cfg.wall_thickness
    u_i, p_i = (0, 1) if horizontal else (1, 0)  # rect index of the along / across axis

    def carve(u0, u1, p0, p1):
        if horizontal:
            ras.carve(u0, p0, u1, p1)
        else:
            ras.carve(p0, u0, p1, u1)

    def xy(u, p):
        return (u, p) if horizontal else (p, u)

    u0, u1 = a.rect[u_i + 2], b.rect[u_i]  # a's far edge, b's near edge along the join
    span_lo, span_hi = max(a.rect[p_i], b.rect[p_i]), min(a.rect[p_i + 2], b.rect[p_i + 2])
    door = float(rng.uniform(*cfg.door_width))
    if a.kind != "junction" and b.kind != "junction":  # room to room
        if a.kind == b.kind == "hall" and rng.random() < 0.6:
            carve(u0 - 0.05, u1 + 0.05, span_lo + 0.2, span_hi - 0.2)  # one larger open hall
            return
        pc = (span_lo + span_hi) / 2
        carve(u0 - 0.05, u1 + 0.05, pc - door / 2, pc + door / 2)
        a.doors.append(xy(u0, pc)); b.doors.append(xy(u1, pc))
        return
    junction = a if a.kind == "junction" else b
    pc = (junction.rect[p_i] + junction.rect[p_i + 2]) / 2
    door = min(door, w)
    c0 = u0 if a.kind == "junction" else u0 + t
    c1 = u1 if b.kind == "junction" else u1 - t
    carve(c0 - 0.01, c1 + 0.01, pc - w / 2, pc + w / 2)
    for cell, lo, hi in ((a, u0 - 0.05, u0 + t + 0.02), (b, u1 - t - 0.02, u1 + 0.05)):
        if cell.kind == "junction":
            continue
        rlo, rhi = cell.rect[p_i] + door / 2 + 0.1, cell.rect[p_i + 2] - door / 2 - 0.1
        dc = min(max(pc, rlo), rhi) if rlo <= rhi else pc
        dc = min(max(dc, pc - (w - door) / 2), pc + (w - door) / 2)  # inside the corridor's end
        carve(lo, hi, dc - door / 2, dc + door / 2)
        cell.doors.append(xy(lo if cell is b else hi, dc))
    if a.kind == b.kind == "junction":
        if rng.random() < cfg.ramp_p:
            _ramp(ramps, platforms, xy(u0, pc), xy(u1, pc), w, cfg, rng)
        elif rng.random() < cfg.side_room_p:
            _side_room(carve, xy, a, b, u0, u1, pc, w, cfg, rng)


def _side_room(carve, xy, a: _Cell, b: _Cell, u0: float, u1: float, pc: float, w: float, cfg: GeneratorConfig, rng) -> None:
    """A room beside a corridor stretch, through a doorway in the corridor's side wall."""
    t = cfg.wall_thickness
    lo, hi = u0 + 0.4, u1 - 0.4
    length = min(hi - lo, float(rng.uniform(2.2, 3.2)))
    if length < 2.0:
        return
    s0 = float(rng.uniform(lo, hi - length))
    side = 1.0 if rng.random() < 0.5 else -1.0
    room_max = cfg.cell_size / 2 - w / 2 - t - 0.35
    depth = min(room_max, float(rng.uniform(1.6, 2.2)))
    if depth < 1.4:
        return
    door = min(float(rng.uniform(*cfg.door_width)), length - 0.4)
    near = pc + side * (w / 2 + t)
    far = near + side * depth
    carve(s0, s0 + length, min(near, far), max(near, far))
    dc = float(rng.uniform(s0 + door / 2 + 0.15, s0 + length - door / 2 - 0.15))
    edge = pc + side * w / 2
    carve(dc - door / 2, dc + door / 2, min(edge, near) - 0.02, max(edge, near) + 0.02)


def _ramp(ramps, platforms, p0, p1, width, cfg: GeneratorConfig, rng) -> None:
    """Up, a platform, down, centred on the straight corridor stretch p0 -> p1 (axis-aligned)."""
    length = math.dist(p0, p1)
    grade = float(rng.uniform(*cfg.incline))
    plat = 0.6
    run = min(2.0, (length - 0.6 - plat) / 2)
    if run < 0.8:
        return
    h = grade * run
    ux, uy = (p1[0] - p0[0]) / length, (p1[1] - p0[1]) / length
    mid = ((p0[0] + p1[0]) / 2, (p0[1] + p1[1]) / 2)
    s0 = -(plat / 2 + run)
    pt = lambda s: (mid[0] + ux * s, mid[1] + uy * s)  # noqa: E731
    ramps.append(Ramp(pt(s0), pt(-plat / 2), width, 0.0, h))
    ramps.append(Ramp(pt(plat / 2), pt(plat / 2 + run), width, h, 0.0))
    size = (plat, width) if abs(ux) > 0.5 else (width, plat)
    platforms.append(Box(mid, (*size, h), 0.0, kind="platform"))


def _mid(rect) -> tuple[float, float]:
    return ((rect[0] + rect[2]) / 2, (rect[1] + rect[3]) / 2)


def _mirror(W, walls, boxes, cylinders, ramps, platforms, centres):
    fx = lambda p: (W - p[0], p[1])  # noqa: E731
    mb = lambda b: Box(fx(b.center), b.size, -b.yaw, b.z, b.kind)  # noqa: E731
    return ([mb(b) for b in walls], [mb(b) for b in boxes], [Cylinder(fx(c.center), c.radius, c.height) for c in cylinders],
            [Ramp(fx(r.start), fx(r.end), r.width, r.z_from, r.z_to) for r in ramps], [mb(b) for b in platforms],
            [(W - c[2], c[1], W - c[0], c[3]) for c in centres])


# ------------------------------------------------------------------------------------------------
# validation and episodes


class GeneratedWorld:
    """A validated generated building and its reachability grid: draws episode starts and goals."""

    def __init__(self, world: World, centres, cfg: GeneratorConfig):
        from scipy import ndimage

        from ..baselines.occupancy import occupancy_grid

        self.world, self.cfg = world, cfg
        self.grid = occupancy_grid(world, 0.05)
        self.inflated = self.grid.inflated(cfg.inflate)
        free = ~self.inflated.occupied
        self.labels, _ = ndimage.label(free)
        comps = set()
        for rect in centres:  # each room's / junction's free space: the component most of it is in
            (r0, r1), (c0, c1) = self.grid.world_to_cell([rect[0], rect[2]], [rect[1], rect[3]])
            sub = self.labels[max(0, min(r0, r1)):max(r0, r1) + 1, max(0, min(c0, c1)):max(c0, c1) + 1]
            sub = sub[sub > 0]
            comps.add(int(np.bincount(sub).argmax()) if sub.size else 0)
        self.valid = len(comps) == 1 and 0 not in comps
        self.component = comps.pop() if self.valid else 0
        clear = self.grid.clearance >= cfg.goal_clearance
        self._goal_cells = np.argwhere((self.labels == self.component) & clear) if self.valid else np.zeros((0, 2), int)
        roomy = self._goal_cells[self.grid.clearance[self._goal_cells[:, 0], self._goal_cells[:, 1]] >= cfg.start_clearance]
        self._start_cells = roomy if len(roomy) else self._goal_cells  # a building of narrow corridors only: anywhere
        self._paths = _CoarsePaths(self.labels == self.component, PATH_BLOCK) if self.valid else None

    def path_lengths(self, xy, cells) -> np.ndarray:
        """Shortest-path length (m, on the inflated grid, 8-connected at ``PATH_BLOCK`` cells) from ``xy`` to
        each of ``cells`` (inf where not joined): the length A* on the occupancy grid finds, to a block."""
        return self._paths.lengths(self._cell(*xy), cells, self.grid.resolution)

    def _cell(self, x, y) -> tuple[int, int]:
        (r,), (c,) = self.grid.world_to_cell([x], [y])
        return int(r), int(c)

    def _point(self, cell) -> tuple[float, float]:
        (x,), (y,) = self.grid.cell_to_world([cell[0]], [cell[1]])
        return float(x), float(y)

    def reachable(self, a, b) -> bool:
        """Both points lie in the building's connected free space (what A* on the inflated grid can join)."""
        ra, ca = self._cell(*a)
        rb, cb = self._cell(*b)
        return bool(self.labels[ra, ca] == self.component == self.labels[rb, cb])

    def episode(self, rng, pose_is_free) -> tuple[Scenario, Pose2D]:
        """A start pose (free, any heading, where the chair can turn in place: ``start_clearance``) and
        ``n_goals`` chained goals ``goal_distance`` apart, each
        reachable from the previous one by a path at most ``max_path_ratio`` times the straight line
        (a wall between them that a path must go round through another door is not a mapless goal)."""
        cells, starts = self._goal_cells, self._start_cells
        for _ in range(200):
            start_xy = self._point(starts[int(rng.integers(len(starts)))])
            pose = Pose2D(*start_xy, float(rng.uniform(-math.pi, math.pi)))
            if pose_is_free(pose):
                break
        else:
            raise RuntimeError("no free start pose found in the generated world")
        goals, prev = [], start_xy
        lo, hi = self.cfg.goal_distance
        pts = np.asarray(self.grid.cell_to_world(cells[:, 0], cells[:, 1])).T
        for _ in range(self.cfg.n_goals):
            d = np.hypot(pts[:, 0] - prev[0], pts[:, 1] - prev[1])
            near = (d >= lo) & (d <= hi)
            # a goal the mapless agent can head for: its path bends round at most a corner, not back through a
            # door (path <= max_path_ratio x the straight line; one block of grid slack)
            path = np.full(len(pts), np.inf)
            path[near] = self.path_lengths(prev, cells[near])
            ok = np.nonzero(near & (path <= self.cfg.max_path_ratio * d + PATH_BLOCK * self.grid.resolution))[0]
            if len(ok) == 0:
                break
            prev = tuple(float(v) for v in pts[ok[int(rng.integers(len(ok)))]])
            goals.append(prev)
        if not goals:
            raise RuntimeError("no goal found at the configured distance in the generated world")
        return Scenario("procedural", pose, tuple(goals), (start_xy, *goals), (), True), pose


PATH_BLOCK = 4  # grid cells per block of the path-length grid (0.2 m at the default 0.05 m resolution)


class _CoarsePaths:
    """Shortest paths on ``free`` coarsened to ``block`` x ``block`` cells (a block is free when any of its
    cells is: the 0.68 m of inflation on each wall side spans whole blocks, so no path leaks through a
    wall, and a 0.9 m door's free lane stays open): 8-connected Dijkstra (scipy.sparse.csgraph)."""

    def __init__(self, free: np.ndarray, block: int):
        from scipy.sparse import coo_matrix

        self.block = block
        rows, cols = -(-free.shape[0] // block), -(-free.shape[1] // block)
        pad = np.zeros((rows * block, cols * block), bool)
        pad[:free.shape[0], :free.shape[1]] = free
        self.free = pad.reshape(rows, block, cols, block).any(axis=(1, 3))
        self.index = -np.ones(self.free.shape, int)
        self.index[self.free] = np.arange(int(self.free.sum()))
        src, dst, w = [], [], []
        for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
            a = self.index[max(0, -dr):rows - max(0, dr), max(0, -dc):cols - max(0, dc)]
            b = self.index[max(0, dr):rows - max(0, -dr) or None, max(0, dc):cols - max(0, -dc) or None]
            m = (a >= 0) & (b >= 0)
            src.append(a[m]), dst.append(b[m]), w.append(np.full(int(m.sum()), math.hypot(dr, dc)))
        n = int(self.free.sum())
        src, dst, w = np.concatenate(src), np.concatenate(dst), np.concatenate(w)
        self.graph = coo_matrix((np.r_[w, w], (np.r_[src, dst], np.r_[dst, src])), shape=(n, n)).tocsr()

    def lengths(self, cell, cells: np.ndarray, res: float) -> np.ndarray:
        from scipy.sparse.csgraph import dijkstra

        out = np.full(len(cells), np.inf)
        node = self.index[cell[0] // self.block, cell[1] // self.block]
        if node < 0 or len(cells) == 0:
            return out
        dist = dijkstra(self.graph, indices=int(node))
        nodes = self.index[cells[:, 0] // self.block, cells[:, 1] // self.block]
        ok = nodes >= 0
        out[ok] = dist[nodes[ok]] * self.block * res
        return out


def generate_world(cfg: GeneratorConfig, rng: np.random.Generator, max_tries: int = 20) -> GeneratedWorld:
    """A validated building from ``rng`` (a layout whose rooms are not all connected is drawn again; with
    the defaults none of 150 drawn was, ``tests/test_generator.py``)."""
    for _ in range(max_tries):
        world, centres = _layout(cfg, rng)
        gen = GeneratedWorld(world, centres, cfg)
        if gen.valid and len(gen._goal_cells) > 0:
            return gen
    raise RuntimeError(f"world.generator: no valid layout in {max_tries} tries; widen the corridors or doors")
