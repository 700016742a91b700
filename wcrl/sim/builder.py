"""Build a :class:`~wcrl.sim.world.World` into a PyBullet client (one builder for every world)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pybullet as pb

from .world import Box, Cylinder, Ramp, World

#: collision group of static world geometry; rays only hit this group (the chair is group 2)
WORLD_GROUP = 1
ROBOT_GROUP = 2

_COLORS = {
    "wall": (0.75, 0.75, 0.72, 1),
    "box": (0.8, 0.5, 0.3, 1),
    "jamb": (0.45, 0.3, 0.2, 1),
    "platform": (0.6, 0.7, 0.6, 1),
    "desk": (0.55, 0.4, 0.25, 1),
    "ramp": (0.5, 0.65, 0.5, 1),
    "cylinder": (0.6, 0.4, 0.6, 1),
}


@dataclass
class BuiltWorld:
    """Body ids of a world in one client. ``ground_ids`` are surfaces the chair drives on."""

    floor_id: int
    ground_ids: set[int] = field(default_factory=set)
    obstacle_ids: list[int] = field(default_factory=list)
    procedural_ids: list[int] = field(default_factory=list)


def _quat_yaw(yaw: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def _static_body(client: int, col: int, vis: int, pos, orn=(0, 0, 0, 1)) -> int:
    body = pb.createMultiBody(0, col, vis, basePosition=pos, baseOrientation=orn, physicsClientId=client)
    pb.setCollisionFilterGroupMask(body, -1, WORLD_GROUP, 0xFF, physicsClientId=client)
    return body


def add_box(client: int, box: Box, visual: bool = True) -> int:
    half = [s / 2 for s in box.size]
    col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=client)
    vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, rgbaColor=_COLORS.get(box.kind, _COLORS["box"]), physicsClientId=client) if visual else -1
    return _static_body(client, col, vis, (box.center[0], box.center[1], box.z + box.size[2] / 2), _quat_yaw(box.yaw))


def add_cylinder(client: int, cyl: Cylinder, visual: bool = True) -> int:
    col = pb.createCollisionShape(pb.GEOM_CYLINDER, radius=cyl.radius, height=cyl.height, physicsClientId=client)
    vis = pb.createVisualShape(pb.GEOM_CYLINDER, radius=cyl.radius, length=cyl.height, rgbaColor=_COLORS["cylinder"], physicsClientId=client) if visual else -1
    return _static_body(client, col, vis, (cyl.center[0], cyl.center[1], cyl.height / 2))


#: PyBullet's limit on the children of one compound collision shape (MAX_COMPOUND_COLLISION_SHAPES);
#: children past it are silently dropped, so compounds are built in chunks of this size
MAX_COMPOUND = 16


def add_compound(client: int, boxes: list[Box], cylinders: list[Cylinder] = ()) -> list[int]:
    """``boxes`` and ``cylinders`` as static bodies with compound collision shapes, at most
    :data:`MAX_COMPOUND` children each.

    A few bodies instead of dozens keep the broadphase small: physics steps and sonar rays are
    cheaper (scripts/bench/bench_env.py). Returns the body ids (none when there is nothing to build).
    """
    items = [("box", b) for b in boxes] + [("cylinder", c) for c in cylinders]
    bodies = []
    for k in range(0, len(items), MAX_COMPOUND):
        chunk = items[k:k + MAX_COMPOUND]
        bodies.append(_compound_body(client, [b for t, b in chunk if t == "box"], [c for t, c in chunk if t == "cylinder"]))
    return bodies


def _compound_body(client: int, boxes: list[Box], cylinders: list[Cylinder]) -> int:
    types, half, radii, lengths, pos, orn = [], [], [], [], [], []
    for b in boxes:
        types.append(pb.GEOM_BOX)
        half.append([s / 2 for s in b.size])
        radii.append(0.0)
        lengths.append(0.0)
        pos.append([b.center[0], b.center[1], b.z + b.size[2] / 2])
        orn.append(_quat_yaw(b.yaw))
    for c in cylinders:
        types.append(pb.GEOM_CYLINDER)
        half.append([0.0, 0.0, 0.0])
        radii.append(c.radius)
        lengths.append(c.height)
        pos.append([c.center[0], c.center[1], c.height / 2])
        orn.append((0.0, 0.0, 0.0, 1.0))
    col = pb.createCollisionShapeArray(types, radii=radii, halfExtents=half, lengths=lengths, collisionFramePositions=pos, collisionFrameOrientations=orn, physicsClientId=client)
    return _static_body(client, col, -1, (0, 0, 0))


def ramp_vertices(ramp: Ramp) -> np.ndarray:
    """The 8 corners of a ramp wedge (floor to its sloped top), in world coordinates."""
    (x0, y0), (x1, y1) = ramp.start, ramp.end
    ux, uy = (x1 - x0) / ramp.length, (y1 - y0) / ramp.length
    nx, ny = -uy * ramp.width / 2, ux * ramp.width / 2
    pts = []
    for (px, py), z in (((x0, y0), ramp.z_from), ((x1, y1), ramp.z_to)):
        for s in (-1, 1):
            pts.append((px + s * nx, py + s * ny, 0.0))
            pts.append((px + s * nx, py + s * ny, max(z, 1e-3)))
    return np.asarray(pts)


def add_ramp(client: int, ramp: Ramp, visual: bool = True) -> int:
    verts = ramp_vertices(ramp)
    center = verts.mean(axis=0)
    local = (verts - center).tolist()
    col = pb.createCollisionShape(pb.GEOM_MESH, vertices=local, physicsClientId=client)
    vis = pb.createVisualShape(pb.GEOM_MESH, vertices=local, indices=_hull_indices(), rgbaColor=_COLORS["ramp"], physicsClientId=client) if visual else -1
    return _static_body(client, col, vis, center.tolist())


def _hull_indices() -> list[int]:
    # corner order from ramp_vertices: start(-side: floor, top), start(+side: floor, top), end(...)
    # 0 s-f, 1 s-t, 2 s+f, 3 s+t, 4 e-f, 5 e-t, 6 e+f, 7 e+t
    quads = [(0, 2, 6, 4), (1, 5, 7, 3), (0, 4, 5, 1), (2, 3, 7, 6), (0, 1, 3, 2), (4, 6, 7, 5)]
    tris = []
    for a, b, c, d in quads:
        tris += [a, b, c, a, c, d]
    return tris


def wall_box(wall) -> Box:
    (x0, y0), (x1, y1) = wall.start, wall.end
    length = math.dist(wall.start, wall.end) + wall.thickness  # overlap at corners
    return Box(((x0 + x1) / 2, (y0 + y1) / 2), (length, wall.thickness, wall.height), math.atan2(y1 - y0, x1 - x0), kind="wall")


def build_world(client: int, world: World, visual: bool = False) -> BuiltWorld:
    """Create the floor and all static geometry of ``world`` in ``client``."""
    # A large thin box rather than GEOM_PLANE: Bullet ray-casts a static plane as a concave shape,
    # which triples the cost of every sonar ray (measured: 121 vs 81 us for 77 rays).
    x0, y0, x1, y1 = world.bounds
    half = [(x1 - x0) / 2 + 5.0, (y1 - y0) / 2 + 5.0, 0.5]
    slab = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=client)
    floor = _static_body(client, slab, -1, ((x0 + x1) / 2, (y0 + y1) / 2, -0.5))
    built = BuiltWorld(floor_id=floor, ground_ids={floor})
    obstacles = [wall_box(w) for w in world.walls] + [b for b in world.boxes if b.kind != "platform"]
    if visual:  # one body each, with visual shapes (GUI debugging)
        built.obstacle_ids += [add_box(client, b, True) for b in obstacles]
        built.obstacle_ids += [add_cylinder(client, c, True) for c in world.cylinders]
    else:
        built.obstacle_ids += add_compound(client, obstacles, list(world.cylinders))
    for box in world.boxes:
        if box.kind == "platform":
            built.ground_ids.add(add_box(client, box, visual))
    for ramp in world.ramps:
        built.ground_ids.add(add_ramp(client, ramp, visual))
    for body in built.ground_ids:
        pb.changeDynamics(body, -1, lateralFriction=1.0, physicsClientId=client)
    return built
