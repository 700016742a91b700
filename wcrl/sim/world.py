"""Declarative world files: schema, validation and loading.

A world file is YAML (see ``wcrl/worlds/*.yaml`` and docs/worlds.md). It lists static geometry
(wall polylines, walls with doors, boxes, cylinders, ramps, platforms, desks, lifts), the
scenarios (a start pose and an ordered list of subgoals, Sec. 3.5.1) and, for the shared-control
arena (Fig. 4.2), the rules for procedurally generated obstacles and goals.

Everything is validated on load; a malformed file raises :class:`WorldFileError` naming the file,
the element and what is wrong. Angles are written in degrees in the files (``yaw_deg``) and held
in radians here.

Hostile files fail fast with one line (:mod:`wcrl.safe_yaml`): only regular files (no directory,
FIFO or device), at most :data:`MAX_WORLD_BYTES`, UTF-8, no YAML anchors/aliases, bounded nesting,
no duplicate keys. Numbers are finite and in range (coordinates within +-:data:`COORD_LIMIT` m,
``max_steps`` at most :data:`MAX_STEPS_LIMIT`). The geometry is checked at load without building
PyBullet: every scenario start pose with the chair's footprint (default :class:`RobotParams`) and
every subgoal in free space (walls, jambs, boxes, desk legs and cylinders at chassis height; ramps
and platforms are drivable), every reference-path point inside the bounds.
"""
from __future__ import annotations

import math
import reprlib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from ..safe_yaml import YAMLInputError, decode_text, one_line, read_regular_file, safe_load

Point = tuple[float, float]

MAX_WORLD_BYTES = 256 * 1024  # the shipped worlds are < 8 KB
COORD_LIMIT = 10_000.0  # m: every length / coordinate of a world file is within +- this
MAX_STEPS_LIMIT = 10_000_000
_repr = reprlib.Repr()
_repr.maxlevel, _repr.maxstring, _repr.maxother, _repr.maxlist, _repr.maxdict = 3, 60, 60, 6, 4


def _int_text(value: int) -> str:
    """An integer for a message: itself, or its size when it is huge (str() of 5000 digits raises)."""
    if abs(value) <= 10 ** 18:
        return str(value)
    if abs(value).bit_length() < 14_000:  # str() of more than 4300 digits raises ValueError (Python >= 3.11)
        return f"an integer of {len(str(abs(value)))} digits"
    return f"an integer of about {round(abs(value).bit_length() * 0.30103)} digits"


def _short(value: Any) -> str:
    """A bounded repr for messages (no deep recursion, no huge strings)."""
    try:
        return _repr.repr(value)
    except Exception:  # noqa: BLE001
        return f"<{type(value).__name__}>"


class WorldFileError(ValueError):
    """A world file that cannot be used, with the place and the reason."""


@dataclass(frozen=True)
class Pose2D:
    x: float
    y: float
    yaw: float  # radians


@dataclass(frozen=True)
class Wall:
    """A straight wall segment (walls, doors and lifts are all reduced to these)."""

    start: Point
    end: Point
    thickness: float
    height: float


@dataclass(frozen=True)
class Box:
    center: Point
    size: tuple[float, float, float]  # x, y, z extents
    yaw: float = 0.0
    z: float = 0.0  # height of the underside above the floor
    kind: str = "box"  # box | platform | desk | jamb (for rendering)


@dataclass(frozen=True)
class Cylinder:
    center: Point
    radius: float
    height: float


@dataclass(frozen=True)
class Ramp:
    """A wedge whose top surface rises linearly from ``z_from`` at ``start`` to ``z_to`` at ``end``."""

    start: Point
    end: Point
    width: float
    z_from: float
    z_to: float

    @property
    def length(self) -> float:
        return math.dist(self.start, self.end)

    @property
    def incline(self) -> float:
        """Grade (rise over run), signed: positive when it climbs from start to end."""
        return (self.z_to - self.z_from) / self.length


@dataclass(frozen=True)
class Scenario:
    name: str
    start: Pose2D
    subgoals: tuple[Point, ...]
    path: tuple[Point, ...]  # reference path: start, intermediate waypoints, subgoals
    tasks: tuple[int, ...] = ()  # WST task numbers (Table 3.2), one per subgoal, when known
    train: bool = True  # drawn by training resets (the combined evaluation scenario is not)


@dataclass(frozen=True)
class ProceduralSpec:
    """Shared-control arena (Fig. 4.2): obstacles re-spawned every ``respawn_every`` episodes."""

    area: tuple[float, float, float, float]
    n_obstacles: int
    size_range: tuple[float, float]
    min_gap: float
    boundary_margin: float
    respawn_every: int
    n_goals: int
    goal_min_distance: float
    shapes: tuple[str, ...] = ("box", "cylinder")
    height: float = 1.0


@dataclass(frozen=True)
class World:
    name: str
    description: str
    bounds: tuple[float, float, float, float]
    walls: tuple[Wall, ...]
    boxes: tuple[Box, ...]
    cylinders: tuple[Cylinder, ...]
    ramps: tuple[Ramp, ...]
    scenarios: tuple[Scenario, ...]
    goal_radius: float = 0.5
    max_steps: int = 2500
    procedural: ProceduralSpec | None = None
    source: str = "<memory>"
    labels: tuple[tuple[Point, str], ...] = field(default=())

    def scenario(self, name_or_index: str | int) -> Scenario:
        if isinstance(name_or_index, int):
            return self.scenarios[name_or_index]
        for sc in self.scenarios:
            if sc.name == name_or_index:
                return sc
        from .segments import SEGMENT_NAME, segment_scenario  # <scenario>_from<k>: wcrl/sim/segments.py

        m = SEGMENT_NAME.match(str(name_or_index))
        if m and any(sc.name == m["base"] for sc in self.scenarios):
            return segment_scenario(self.scenario(m["base"]), int(m["k"]), self.goal_radius)
        raise KeyError(f"world {self.name!r} has no scenario {name_or_index!r}; has {[s.name for s in self.scenarios]} "
                       "(and <scenario>_from<k>: the scenario from its subgoal k on)")


# ----------------------------------------------------------------------------------------------
# Parsing helpers: every failure names the element path.


class _Ctx:
    def __init__(self, source: str):
        self.source = source
        self.at = "top level"  # the element being read (named by the safety net of parse_world)

    def fail(self, where: str, msg: str):
        raise WorldFileError(f"{self.source}: {where}: {msg}")

    def number(self, value: Any, where: str, *, positive=False, nonneg=False, limit: float = COORD_LIMIT) -> float:
        self.at = where
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(where, f"expected a finite number, got {_short(value)}")
        if isinstance(value, int) and abs(value) > limit:  # a 400-digit integer: no float conversion at all
            self.fail(where, f"expected a finite number within +-{limit:g}, got {_int_text(value)}")
        if not math.isfinite(value):
            self.fail(where, f"expected a finite number, got {value!r}")
        if abs(value) > limit:
            self.fail(where, f"expected a finite number within +-{limit:g}, got {value:g}")
        if positive and value <= 0:
            self.fail(where, f"must be > 0, got {value}")
        if nonneg and value < 0:
            self.fail(where, f"must be >= 0, got {value}")
        return float(value)

    def integer(self, value: Any, where: str, lo: int, hi: int) -> int:
        self.at = where
        if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
            shown = _int_text(value) if isinstance(value, int) and not isinstance(value, bool) else _short(value)
            self.fail(where, f"expected an integer in [{lo}, {hi}], got {shown}")
        return int(value)

    def string(self, value: Any, where: str, max_len: int = 10_000, empty: bool = False) -> str:
        self.at = where
        if not isinstance(value, str) or (not empty and not value) or len(value) > max_len:
            self.fail(where, f"expected a {'' if empty else 'non-empty '}string of at most {max_len} characters, got {_short(value)}")
        return value

    def point(self, value: Any, where: str) -> Point:
        self.at = where
        if not isinstance(value, (list, tuple)) or len(value) != 2:
            self.fail(where, f"expected a point [x, y], got {_short(value)}")
        return (self.number(value[0], where + "[0]"), self.number(value[1], where + "[1]"))

    def points(self, value: Any, where: str, min_len=1) -> list[Point]:
        self.at = where
        if not isinstance(value, (list, tuple)) or len(value) < min_len:
            self.fail(where, f"expected a list of at least {min_len} [x, y] points, got {_short(value)}")
        return [self.point(p, f"{where}[{i}]") for i, p in enumerate(value)]

    def mapping(self, value: Any, where: str, required: set[str], optional: set[str]) -> dict:
        self.at = where
        if not isinstance(value, dict):
            self.fail(where, f"expected a mapping, got {type(value).__name__}")
        if not all(isinstance(k, str) for k in value):
            self.fail(where, f"keys must be strings, got {_short([k for k in value if not isinstance(k, str)])}")
        missing = sorted(required - set(value))
        if missing:
            self.fail(where, f"missing key(s) {missing}")
        unknown = sorted(set(value) - required - optional)
        if unknown:
            self.fail(where, f"unknown key(s) {unknown}; allowed: {sorted(required | optional)}")
        return value

    def pose(self, value: Any, where: str) -> Pose2D:
        m = self.mapping(value, where, {"x", "y"}, {"yaw_deg"})
        return Pose2D(
            self.number(m["x"], where + ".x"),
            self.number(m["y"], where + ".y"),
            math.radians(self.number(m.get("yaw_deg", 0.0), where + ".yaw_deg")),
        )


_TOP_KEYS = {
    "name", "description", "bounds", "wall_height", "wall_thickness", "walls", "doors", "boxes",
    "cylinders", "ramps", "platforms", "desks", "lifts", "scenarios", "goal_radius", "max_steps",
    "procedural", "labels",
}


def _segments(poly: list[Point], thickness: float, height: float) -> list[Wall]:
    return [Wall(a, b, thickness, height) for a, b in zip(poly[:-1], poly[1:]) if math.dist(a, b) > 1e-9]


def _door_walls(ctx: _Ctx, d: dict, where: str, thickness: float, height: float) -> tuple[list[Wall], list[Box]]:
    """A wall from ``from`` to ``to`` with a door opening of ``width`` centred ``at`` metres along it.

    The opening is framed by two jambs (boxes a little thicker than the wall) so that hitting the
    frame is a collision like hitting any wall.
    """
    a = ctx.point(d["from"], where + ".from")
    b = ctx.point(d["to"], where + ".to")
    length = math.dist(a, b)
    width = ctx.number(d.get("width", 0.9), where + ".width", positive=True)
    jamb = ctx.number(d.get("jamb", 0.05), where + ".jamb", positive=True)
    at = ctx.number(d.get("at", length / 2), where + ".at")
    if not (width / 2 + jamb <= at <= length - width / 2 - jamb):
        ctx.fail(where, f"door of width {width} at {at} m does not fit in a wall of length {length:.3f} m")
    ux, uy = (b[0] - a[0]) / length, (b[1] - a[1]) / length

    def along(s: float) -> Point:
        return (a[0] + ux * s, a[1] + uy * s)

    lo, hi = at - width / 2, at + width / 2
    walls = _segments([a, along(lo - jamb)], thickness, height) + _segments([along(hi + jamb), b], thickness, height)
    yaw = math.atan2(uy, ux)
    jambs = [
        Box(along(lo - jamb / 2), (jamb, thickness * 1.6, height), yaw, kind="jamb"),
        Box(along(hi + jamb / 2), (jamb, thickness * 1.6, height), yaw, kind="jamb"),
    ]
    return walls, jambs


def _lift(ctx: _Ctx, d: dict, where: str, thickness: float, height: float) -> tuple[list[Wall], list[Box]]:
    """A lift car (Table 3.2 task 10, Fig. 4.11): a closed room of ``size`` with one 90 cm door.

    ``door_side`` is one of -x, +x, -y, +y in the lift's own frame (before ``yaw_deg``);
    ``door_offset`` (m, default 0: centred) moves the door's centre along that wall, in the lift's
    frame: along y for the +-x sides, along x for the +-y sides.
    """
    c = ctx.point(d["center"], where + ".center")
    size = ctx.point(d["size"], where + ".size")
    if size[0] <= 0 or size[1] <= 0:
        ctx.fail(where + ".size", f"must be positive, got {size}")
    yaw = math.radians(ctx.number(d.get("yaw_deg", 0.0), where + ".yaw_deg"))
    side = d.get("door_side", "-x")
    if not isinstance(side, str) or side not in ("-x", "+x", "-y", "+y"):
        ctx.fail(where + ".door_side", f"must be one of -x, +x, -y, +y, got {_short(side)}")
    hx, hy = (size[0] + thickness) / 2, (size[1] + thickness) / 2
    cy, sy = math.cos(yaw), math.sin(yaw)

    def world(p: Point) -> Point:
        return (c[0] + cy * p[0] - sy * p[1], c[1] + sy * p[0] + cy * p[1])

    corners = {"-x": [(-hx, hy), (-hx, -hy)], "+x": [(hx, -hy), (hx, hy)], "-y": [(-hx, -hy), (hx, -hy)], "+y": [(hx, hy), (-hx, hy)]}
    walls: list[Wall] = []
    jambs: list[Box] = []
    for s, (p0, p1) in corners.items():
        seg = [world(p0), world(p1)]
        if s == side:
            off = ctx.number(d.get("door_offset", 0.0), where + ".door_offset")
            at = {"-x": hy - off, "+x": hy + off, "-y": hx + off, "+y": hx - off}[s]
            door = {"from": list(seg[0]), "to": list(seg[1]), "width": d.get("door_width", 0.9), "at": at}
            w, j = _door_walls(ctx, door, where + ".door", thickness, height)
            walls += w
            jambs += j
        else:
            walls += _segments(seg, thickness, height)
    return walls, jambs


def _procedural(ctx: _Ctx, d: Any, where: str) -> ProceduralSpec:
    keys = {"area", "n_obstacles", "size_range", "min_gap", "boundary_margin", "respawn_every", "n_goals", "goal_min_distance"}
    m = ctx.mapping(d, where, keys, {"shapes", "height"})
    area = m["area"]
    if not isinstance(area, list) or len(area) != 4:
        ctx.fail(where + ".area", "expected [xmin, ymin, xmax, ymax]")
    area_t = tuple(ctx.number(v, f"{where}.area[{i}]") for i, v in enumerate(area))
    if area_t[2] <= area_t[0] or area_t[3] <= area_t[1]:
        ctx.fail(where + ".area", f"empty area {area_t}")
    lo, hi = ctx.point(m["size_range"], where + ".size_range")
    if not 0 < lo <= hi:
        ctx.fail(where + ".size_range", f"need 0 < min <= max, got {[lo, hi]}")
    raw_shapes = m.get("shapes", ["box", "cylinder"])
    if not isinstance(raw_shapes, list) or not raw_shapes or not all(isinstance(s, str) and s in ("box", "cylinder") for s in raw_shapes):
        ctx.fail(where + ".shapes", f"shapes must be a non-empty list of box/cylinder, got {_short(raw_shapes)}")
    shapes = tuple(raw_shapes)
    ints = {}
    for k, i_lo, i_hi in (("n_obstacles", 0, 1000), ("respawn_every", 1, 10 ** 9), ("n_goals", 1, 1000)):
        ints[k] = ctx.integer(m[k], f"{where}.{k}", i_lo, i_hi)
    return ProceduralSpec(
        area=area_t, n_obstacles=ints["n_obstacles"], size_range=(lo, hi),
        min_gap=ctx.number(m["min_gap"], where + ".min_gap", positive=True),
        boundary_margin=ctx.number(m["boundary_margin"], where + ".boundary_margin", nonneg=True),
        respawn_every=ints["respawn_every"], n_goals=ints["n_goals"],
        goal_min_distance=ctx.number(m["goal_min_distance"], where + ".goal_min_distance", nonneg=True),
        shapes=shapes, height=ctx.number(m.get("height", 1.0), where + ".height", positive=True),
    )


def _list(ctx: _Ctx, data: dict, key: str) -> list:
    value = data.get(key, []) or []
    if not isinstance(value, list):
        ctx.fail(key, f"expected a list, got {type(value).__name__}")
    return value


def parse_world(data: Any, source: str = "<memory>") -> World:
    """Validate a world description (the parsed YAML) and build a :class:`World`."""
    ctx = _Ctx(source)
    try:
        return _parse_world(ctx, data, source)
    except WorldFileError:
        raise
    except (TypeError, ValueError, KeyError, IndexError, AttributeError, OverflowError, RecursionError) as exc:
        # a shape of data no check above expected: still one line naming the element
        raise WorldFileError(f"{source}: {ctx.at}: malformed ({type(exc).__name__}: {_short(str(exc))[1:-1]})") from None


def _parse_world(ctx: "_Ctx", data: Any, source: str) -> World:
    if not isinstance(data, dict):
        ctx.fail("top level", f"expected a mapping, got {type(data).__name__}")
    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        ctx.fail("top level", f"unknown key(s) {unknown}; allowed: {sorted(_TOP_KEYS)}")
    for k in ("name", "bounds", "scenarios"):
        if k not in data:
            ctx.fail("top level", f"missing key {k!r}")
    name = ctx.string(data["name"], "name", max_len=200)
    description = ctx.string(data.get("description", "") or "", "description", max_len=100_000, empty=True)
    b = data["bounds"]
    ctx.at = "bounds"
    if not isinstance(b, list) or len(b) != 4:
        ctx.fail("bounds", "expected [xmin, ymin, xmax, ymax]")
    bounds = tuple(ctx.number(v, f"bounds[{i}]") for i, v in enumerate(b))
    if bounds[2] <= bounds[0] or bounds[3] <= bounds[1]:
        ctx.fail("bounds", f"empty bounds {bounds}")
    height = ctx.number(data.get("wall_height", 1.0), "wall_height", positive=True)
    thick = ctx.number(data.get("wall_thickness", 0.1), "wall_thickness", positive=True)

    walls: list[Wall] = []
    boxes: list[Box] = []
    for i, poly in enumerate(_list(ctx, data, "walls")):
        walls += _segments(ctx.points(poly, f"walls[{i}]", min_len=2), thick, height)
    for i, d in enumerate(_list(ctx, data, "doors")):
        where = f"doors[{i}]"
        ctx.mapping(d, where, {"from", "to"}, {"width", "at", "jamb"})
        w, j = _door_walls(ctx, d, where, thick, height)
        walls += w
        boxes += j
    for i, d in enumerate(_list(ctx, data, "lifts")):
        where = f"lifts[{i}]"
        ctx.mapping(d, where, {"center", "size"}, {"yaw_deg", "door_side", "door_width", "door_offset"})
        w, j = _lift(ctx, d, where, thick, height)
        walls += w
        boxes += j
    for i, d in enumerate(_list(ctx, data, "boxes")):
        where = f"boxes[{i}]"
        ctx.mapping(d, where, {"center", "size"}, {"yaw_deg"})
        size = d["size"]
        if not isinstance(size, list) or len(size) != 3:
            ctx.fail(where + ".size", "expected [sx, sy, sz]")
        size_t = tuple(ctx.number(v, f"{where}.size[{k}]", positive=True) for k, v in enumerate(size))
        boxes.append(Box(ctx.point(d["center"], where + ".center"), size_t, math.radians(ctx.number(d.get("yaw_deg", 0), where + ".yaw_deg"))))
    for i, d in enumerate(_list(ctx, data, "platforms")):
        where = f"platforms[{i}]"
        ctx.mapping(d, where, {"center", "size", "height"}, {"yaw_deg"})
        sx, sy = ctx.point(d["size"], where + ".size")
        if sx <= 0 or sy <= 0:
            ctx.fail(where + ".size", f"must be positive, got {[sx, sy]}")
        h = ctx.number(d["height"], where + ".height", positive=True)
        boxes.append(Box(ctx.point(d["center"], where + ".center"), (sx, sy, h), math.radians(ctx.number(d.get("yaw_deg", 0), where + ".yaw_deg")), kind="platform"))
    for i, d in enumerate(_list(ctx, data, "desks")):
        where = f"desks[{i}]"
        ctx.mapping(d, where, {"center", "size"}, {"height", "yaw_deg", "leg"})
        c = ctx.point(d["center"], where + ".center")
        sx, sy = ctx.point(d["size"], where + ".size")
        h = ctx.number(d.get("height", 0.75), where + ".height", positive=True)
        leg = ctx.number(d.get("leg", 0.05), where + ".leg", positive=True)
        if sx <= 2 * leg or sy <= 2 * leg:
            ctx.fail(where + ".size", f"must exceed twice the leg size {leg} in both directions, got {[sx, sy]}")
        if h <= 0.04:
            ctx.fail(where + ".height", f"must exceed the 0.04 m desk top, got {h}")
        yaw = math.radians(ctx.number(d.get("yaw_deg", 0), where + ".yaw_deg"))
        top = 0.04
        boxes.append(Box(c, (sx, sy, top), yaw, z=h - top, kind="desk"))
        cy, sn = math.cos(yaw), math.sin(yaw)
        for lx in (-1, 1):
            for ly in (-1, 1):
                ox, oy = lx * (sx / 2 - leg / 2), ly * (sy / 2 - leg / 2)
                boxes.append(Box((c[0] + cy * ox - sn * oy, c[1] + sn * ox + cy * oy), (leg, leg, h - top), yaw, kind="desk"))
    cylinders = []
    for i, d in enumerate(_list(ctx, data, "cylinders")):
        where = f"cylinders[{i}]"
        ctx.mapping(d, where, {"center", "radius"}, {"height"})
        cylinders.append(Cylinder(ctx.point(d["center"], where + ".center"), ctx.number(d["radius"], where + ".radius", positive=True), ctx.number(d.get("height", height), where + ".height", positive=True)))
    ramps = []
    for i, d in enumerate(_list(ctx, data, "ramps")):
        where = f"ramps[{i}]"
        ctx.mapping(d, where, {"from", "to", "width", "z_from", "z_to"}, {"incline"})
        r = Ramp(ctx.point(d["from"], where + ".from"), ctx.point(d["to"], where + ".to"),
                 ctx.number(d["width"], where + ".width", positive=True),
                 ctx.number(d["z_from"], where + ".z_from", nonneg=True), ctx.number(d["z_to"], where + ".z_to", nonneg=True))
        if r.length < 1e-6:
            ctx.fail(where, "ramp has zero length")
        if "incline" in d:
            stated = ctx.number(d["incline"], where + ".incline")
            if abs(stated - r.incline) > 1e-3:
                ctx.fail(where, f"stated incline {stated} does not match the geometry ({r.incline:.4f} = rise/run)")
        ramps.append(r)

    goal_radius = ctx.number(data.get("goal_radius", 0.5), "goal_radius", positive=True)
    scenarios = []
    raw_sc = data["scenarios"]
    if not isinstance(raw_sc, list):
        ctx.fail("scenarios", "expected a list")
    for i, d in enumerate(raw_sc):
        where = f"scenarios[{i}]"
        ctx.mapping(d, where, {"name", "start", "subgoals"}, {"path", "tasks", "train"})
        start = ctx.pose(d["start"], where + ".start")
        if not (bounds[0] <= start.x <= bounds[2] and bounds[1] <= start.y <= bounds[3]):
            ctx.fail(where + ".start", f"({start.x}, {start.y}) lies outside the world bounds {bounds}")
        sc_name = ctx.string(d["name"], where + ".name", max_len=200)
        subgoals = ctx.points(d["subgoals"], where + ".subgoals", min_len=0 if data.get("procedural") else 1)
        path = ctx.points(d.get("path", []) or [[start.x, start.y]] + [list(g) for g in subgoals], where + ".path", min_len=1)
        tasks = d.get("tasks", []) or []
        if tasks and (not isinstance(tasks, list) or len(tasks) != len(subgoals)
                      or not all(isinstance(t, int) and not isinstance(t, bool) and 0 <= t <= 1000 for t in tasks)):
            ctx.fail(where + ".tasks", f"expected one integer WST task per subgoal ({len(subgoals)}), got {_short(tasks)}")
        for k, g in enumerate(subgoals):
            if not (bounds[0] <= g[0] <= bounds[2] and bounds[1] <= g[1] <= bounds[3]):
                ctx.fail(f"{where}.subgoals[{k}]", f"{g} lies outside the world bounds {bounds}")
        for k, p in enumerate(path):
            if not (bounds[0] <= p[0] <= bounds[2] and bounds[1] <= p[1] <= bounds[3]):
                ctx.fail(f"{where}.path[{k}]", f"{p} lies outside the world bounds {bounds}")
        for k, g in enumerate(subgoals):  # on a vertex, or (a goal past a turn spot, e.g. the lift's) within reach of one
            if not any(math.dist(g, p) < goal_radius for p in path):
                ctx.fail(where + ".path", f"the reference path must pass through every subgoal or within the goal radius "
                                          f"({goal_radius:g} m) of it at a vertex; it misses subgoals[{k}] = {list(g)}")
        train = d.get("train", True)
        if not isinstance(train, bool):
            ctx.fail(where + ".train", f"expected true or false, got {_short(train)}")
        scenarios.append(Scenario(sc_name, start, tuple(subgoals), tuple(path), tuple(tasks), train))
    if not scenarios:
        ctx.fail("scenarios", "a world needs at least one scenario")
    names = [s.name for s in scenarios]
    if len(set(names)) != len(names):
        ctx.fail("scenarios", f"duplicate scenario names {names}")
    labels = tuple(
        (ctx.point(lab["at"], f"labels[{i}].at"), ctx.string(lab["text"], f"labels[{i}].text", max_len=200))
        for i, lab in enumerate(_list(ctx, data, "labels"))
        if ctx.mapping(lab, f"labels[{i}]", {"at", "text"}, set()) is not None
    )
    max_steps = data.get("max_steps", 2500)
    ctx.at = "max_steps"
    if isinstance(max_steps, bool) or not isinstance(max_steps, int) or not 1 <= max_steps <= MAX_STEPS_LIMIT:
        shown = _int_text(max_steps) if isinstance(max_steps, int) and not isinstance(max_steps, bool) else _short(max_steps)
        ctx.fail("max_steps", f"expected a positive integer of at most {MAX_STEPS_LIMIT}, got {shown}")
    _check_free_space(ctx, walls, boxes, cylinders, scenarios)
    return World(
        name=name, description=description, bounds=bounds, walls=tuple(walls),
        boxes=tuple(boxes), cylinders=tuple(cylinders), ramps=tuple(ramps), scenarios=tuple(scenarios),
        goal_radius=goal_radius,
        max_steps=max_steps,
        procedural=_procedural(ctx, data["procedural"], "procedural") if data.get("procedural") else None,
        source=source, labels=labels,
    )


# ----------------------------------------------------------------------------------------------
# Geometry at load: starts and subgoals in free space (plain 2-D geometry, no PyBullet).

#: the chair's footprint in its base frame (axle midpoint): RobotParams' defaults (length 1.10,
#: rear overhang 0.30, width 0.64), and the chassis top (ground clearance + height): obstacles
#: whose underside is higher (a desk top) are driven under
_FOOTPRINT = (-0.30, 0.80, -0.32, 0.32)
_CHASSIS_TOP = 0.58
_TOUCH = 0.01  # m: a footprint that only touches an obstacle (within 1 cm) is not inside it


def _rect(center: Point, hx: float, hy: float, yaw: float) -> list[Point]:
    c, s = math.cos(yaw), math.sin(yaw)
    return [(center[0] + c * x - s * y, center[1] + s * x + c * y) for x, y in ((-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy))]


def _footprint(pose: Pose2D, shrink: float = _TOUCH) -> list[Point]:
    x0, x1, y0, y1 = _FOOTPRINT
    x0, x1, y0, y1 = x0 + shrink, x1 - shrink, y0 + shrink, y1 - shrink
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    return [(pose.x + c * x - s * y, pose.y + s * x + c * y) for x, y in ((x0, y0), (x1, y0), (x1, y1), (x0, y1))]


def _overlap(p: list[Point], q: list[Point]) -> bool:
    """Two convex polygons overlap (separating-axis test)."""
    for poly in (p, q):
        for i in range(len(poly)):
            (ax, ay), (bx, by) = poly[i], poly[(i + 1) % len(poly)]
            nx, ny = ay - by, bx - ax
            pa = [nx * x + ny * y for x, y in p]
            qa = [nx * x + ny * y for x, y in q]
            if max(pa) <= min(qa) or max(qa) <= min(pa):
                return False
    return True


def _inside(pt: Point, poly: list[Point]) -> bool:
    sign = 0
    for i in range(len(poly)):
        (ax, ay), (bx, by) = poly[i], poly[(i + 1) % len(poly)]
        cross = (bx - ax) * (pt[1] - ay) - (by - ay) * (pt[0] - ax)
        if abs(cross) < 1e-12:
            continue
        if sign == 0:
            sign = 1 if cross > 0 else -1
        elif (cross > 0) != (sign > 0):
            return False
    return True


def _seg_dist(pt: Point, a: Point, b: Point) -> float:
    dx, dy = b[0] - a[0], b[1] - a[1]
    t = 0.0 if dx == dy == 0 else max(0.0, min(1.0, ((pt[0] - a[0]) * dx + (pt[1] - a[1]) * dy) / (dx * dx + dy * dy)))
    return math.dist(pt, (a[0] + t * dx, a[1] + t * dy))


def _circle_overlap(center: Point, r: float, poly: list[Point]) -> bool:
    if _inside(center, poly):
        return True
    return min(_seg_dist(center, poly[i], poly[(i + 1) % len(poly)]) for i in range(len(poly))) < r


def _solids(walls: list[Wall], boxes: list[Box], cylinders: list[Cylinder]) -> list[tuple[str, list[Point] | None, Any]]:
    """What the chair cannot stand in: (description, polygon or None, cylinder)."""
    out: list[tuple[str, list[Point] | None, Any]] = []
    for w in walls:
        (x0, y0), (x1, y1) = w.start, w.end
        length = math.dist(w.start, w.end) + w.thickness  # as builder.wall_box
        poly = _rect(((x0 + x1) / 2, (y0 + y1) / 2), length / 2, w.thickness / 2, math.atan2(y1 - y0, x1 - x0))
        out.append((f"the wall from ({x0:g}, {y0:g}) to ({x1:g}, {y1:g})", poly, None))
    for b in boxes:
        if b.kind == "platform" or b.z >= _CHASSIS_TOP:
            continue  # drivable, or above the chassis (a desk top)
        out.append((f"the {b.kind} at ({b.center[0]:g}, {b.center[1]:g})", _rect(b.center, b.size[0] / 2, b.size[1] / 2, b.yaw), None))
    for c in cylinders:
        out.append((f"the cylinder at ({c.center[0]:g}, {c.center[1]:g})", None, c))
    return out


def _check_free_space(ctx: "_Ctx", walls, boxes, cylinders, scenarios) -> None:
    """Every start pose (the chair's footprint) and every subgoal (a point) clear of every solid."""
    solids = _solids(walls, boxes, cylinders)
    for i, sc in enumerate(scenarios):
        ctx.at = f"scenarios[{i}].start"
        fp = _footprint(sc.start)
        for what, poly, cyl in solids:
            hit = _overlap(fp, poly) if poly is not None else _circle_overlap(cyl.center, cyl.radius - _TOUCH, fp)
            if hit:
                ctx.fail(f"scenarios[{i}].start", f"the chair at ({sc.start.x:g}, {sc.start.y:g}, {math.degrees(sc.start.yaw):g} deg) "
                         f"overlaps {what}: a start pose must be in free space")
        for k, g in enumerate(sc.subgoals):
            for what, poly, cyl in solids:
                inside = _inside(g, poly) if poly is not None else math.dist(g, cyl.center) < cyl.radius
                if inside:
                    ctx.fail(f"scenarios[{i}].subgoals[{k}]", f"{list(g)} lies inside {what}: a subgoal must be in free space")


def available_worlds() -> list[str]:
    """Names of the worlds shipped in ``wcrl/worlds``."""
    folder = resources.files("wcrl") / "worlds"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".yaml"))


def load_world(name_or_path: str | Path) -> World:
    """Load a shipped world by name (``wst_train``) or any world file by path, validated."""
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml") or path.exists():
        if not path.exists():
            raise WorldFileError(f"world file {str(path)!r} does not exist")
        source = str(path)
        try:
            text = read_regular_file(path, MAX_WORLD_BYTES, what="world file")
        except YAMLInputError as exc:
            raise WorldFileError(str(exc)) from None
    else:
        names = available_worlds()
        if str(name_or_path) not in names:
            raise WorldFileError(f"unknown world {str(name_or_path)!r}; shipped worlds: {names} (or give a path to a .yaml file)")
        res = resources.files("wcrl") / "worlds" / f"{name_or_path}.yaml"
        source = f"wcrl/worlds/{name_or_path}.yaml"
        try:
            text = decode_text(res.read_bytes(), source, MAX_WORLD_BYTES, what="world file")
        except YAMLInputError as exc:
            raise WorldFileError(str(exc)) from None
    try:
        data = safe_load(text, source, max_bytes=MAX_WORLD_BYTES)
    except YAMLInputError as exc:
        raise WorldFileError(str(exc)) from None
    except yaml.YAMLError as exc:
        raise WorldFileError(f"{source}: not valid YAML: {one_line(exc)}") from None
    return parse_world(data, source)


def load_world_config(world_cfg) -> World:
    """The world a ``world`` config group names: its ``file`` when set, else the shipped world ``name``."""
    return load_world(world_cfg.get("file") or world_cfg.name)
