"""The shipped worlds: they load, render, match the thesis's numbers, and the chair fits their paths."""
from __future__ import annotations

import math

import numpy as np
import pybullet as pb
import pytest

from wcrl.geometry import point_along, polyline_length
from wcrl.render import render_world, save_world_png
from wcrl.sim.builder import wall_box
from wcrl.sim.procedural import sample_arena
from wcrl.sim.robot import RobotParams
from wcrl.sim.simulator import WheelchairSim
from wcrl.sim.world import Box, Pose2D, available_worlds, load_world

WORLDS = available_worlds()
EXPECTED = {"wst_train", "wst_train_tight", "wst_unseen", "arena", "real_circuit", "empty_hall"}


@pytest.fixture(scope="module")
def worlds():
    return {name: load_world(name) for name in WORLDS}


def test_the_shipped_worlds():
    assert EXPECTED <= set(WORLDS)


@pytest.mark.slow
@pytest.mark.parametrize("name", WORLDS)
def test_world_loads_and_renders(name, worlds, tmp_path):
    world = worlds[name]
    assert world.scenarios and world.walls
    fig = render_world(world, title=name, dpi=40)
    assert fig.axes and fig.axes[0].get_aspect() == 1.0
    out = save_world_png(world, tmp_path / "sub" / f"{name}.png", dpi=40)
    assert out.exists() and out.stat().st_size > 1000
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_render_with_trajectories_and_arena(worlds, tmp_path):
    world = worlds["arena"]
    layout = sample_arena(world.procedural, world, RobotParams(), np.random.default_rng(0))
    traj = [
        {"xy": np.array([[1.0, 1.0, 0.0], [3.0, 2.0, 0.5], [5.0, 5.0, 1.0]]), "label": "run 1",
         "crashes": np.array([[3.0, 2.0]])},
        {"xy": [[2.0, 2.0], [4.0, 4.0]], "label": "run 2", "color": "black"},
    ]
    fig = render_world(world, path=tmp_path / "a.png", trajectories=traj, arena=layout, dpi=40)
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert {"run 1", "run 2", "crash", "sampled obstacle"} <= set(labels)
    assert (tmp_path / "a.png").stat().st_size > 1000


def test_every_subgoal_lies_on_its_path(worlds):
    """On a vertex of its reference path, except Sc.2's lift goal, which lies within the goal radius past the
    turn spot's vertex (tests/test_segments.py)."""
    off = []
    for world in worlds.values():
        for sc in world.scenarios:
            for g in sc.subgoals:
                d = min(math.dist(g, p) for p in sc.path)
                assert d < world.goal_radius, (world.name, sc.name, g)
                if d > 1e-9:
                    off.append((world.name, sc.name, tuple(g)))
    assert sorted(off) == [("wst_train", "combined", (15.35, 2.95)), ("wst_train", "sc2", (15.35, 2.95))]


def test_a_path_that_misses_a_subgoal_is_refused_by_name():
    data = {"name": "w", "bounds": [0, 0, 10, 10], "goal_radius": 0.5,
            "scenarios": [{"name": "s", "start": {"x": 1, "y": 1, "yaw_deg": 0}, "subgoals": [[5, 1], [5, 5]],
                           "path": [[1, 1], [5, 1], [5, 4.4]]}]}
    from wcrl.sim.world import parse_world

    with pytest.raises(ValueError, match=r"scenarios\[0\]\.path.*misses subgoals\[1\] = \[5(\.0)?, 5(\.0)?\]"):
        parse_world(data)
    data["scenarios"][0]["path"][-1] = [5, 4.6]  # 0.4 m short: within the goal radius, accepted
    assert tuple(parse_world(data).scenarios[0].subgoals[1]) == (5.0, 5.0)


# ---------------------------------------------------------------------------------------- arena


@pytest.mark.parametrize("seed", range(20))
def test_arena_sampling_respects_gap_and_margin(seed, worlds):
    world = worlds["arena"]
    spec = world.procedural
    layout = sample_arena(spec, world, RobotParams(), np.random.default_rng(seed))
    d = layout.discs
    assert len(d) == spec.n_obstacles == len(layout.boxes) + len(layout.cylinders)
    for i in range(len(d)):
        for j in range(i):
            gap = math.hypot(d[i, 0] - d[j, 0], d[i, 1] - d[j, 1]) - d[i, 2] - d[j, 2]
            assert gap >= spec.min_gap - 1e-9
    x0, y0, x1, y1 = spec.area
    m = spec.boundary_margin
    assert np.all(d[:, 0] - d[:, 2] >= x0 + m - 1e-9) and np.all(d[:, 0] + d[:, 2] <= x1 - m + 1e-9)
    assert np.all(d[:, 1] - d[:, 2] >= y0 + m - 1e-9) and np.all(d[:, 1] + d[:, 2] <= y1 - m + 1e-9)
    lo, hi = spec.size_range
    for b in layout.boxes:
        assert lo <= b.size[0] <= hi and lo <= b.size[1] <= hi
    for c in layout.cylinders:
        assert lo / 2 <= c.radius <= hi / 2


def test_arena_area_is_the_inside_of_its_walls(worlds):
    world = worlds["arena"]
    x0, y0, x1, y1 = world.procedural.area
    faces_x = sorted({round(w.start[0] + s * w.thickness / 2, 6) for w in world.walls if w.start[0] == w.end[0] for s in (-1, 1)})
    faces_y = sorted({round(w.start[1] + s * w.thickness / 2, 6) for w in world.walls if w.start[1] == w.end[1] for s in (-1, 1)})
    assert x0 in faces_x and x1 in faces_x and y0 in faces_y and y1 in faces_y
    assert world.max_steps == 1000


# ---------------------------------------------------------------------------------------- real circuit


def test_real_circuit_is_a_loop_through_the_lift(worlds):
    world = worlds["real_circuit"]
    sc = world.scenario("circuit")
    assert math.dist(sc.subgoals[-1], (sc.start.x, sc.start.y)) <= 0.5
    jambs = [b for b in world.boxes if b.kind == "jamb"]
    assert len(jambs) == 2  # the lift door, 0.9 m, in the middle of the lift's south wall
    door_centre = tuple(np.mean([j.center for j in jambs], axis=0))
    assert math.dist(door_centre, (11.0, 6.70)) < 1e-9
    assert abs(_door_gaps(world)[0] - 0.9) < 1e-3
    assert any(math.dist(g, (11.0, 7.75)) < 1e-9 for g in sc.subgoals)  # the lift centre
    assert world.max_steps == 4000


# ---------------------------------------------------------------------------------------- WST track


def _door_gaps(world) -> list[float]:
    """Clear width of every door: the distance between its two jambs' inner faces."""
    jambs = [b for b in world.boxes if b.kind == "jamb"]
    gaps = []
    for i in range(0, len(jambs), 2):  # the parser emits each door's two jambs in a row
        a, b = jambs[i], jambs[i + 1]
        gaps.append(math.dist(a.center, b.center) - a.size[0] / 2 - b.size[0] / 2)
    return gaps


def test_wst_train_covers_the_11_tasks(worlds):
    world = worlds["wst_train"]
    tasks = sorted(t for sc in world.scenarios if sc.train for t in sc.tasks)
    assert tasks == list(range(1, 12))
    combined = [sc for sc in world.scenarios if sc.name == "combined"]
    assert combined and not combined[0].train and sorted(combined[0].tasks) == list(range(1, 12))
    assert not world.scenario("link").train  # the thesis's protocol trains on Sc.1 and Sc.2 only


def test_wst_train_ramps_and_doors(worlds):
    world = worlds["wst_train"]
    inclines = sorted(round(r.incline, 6) for r in world.ramps)
    assert inclines == [-0.1, 0.05]
    assert sorted(round(abs(r.incline), 6) for r in world.ramps) == [0.05, 0.1]
    gaps = _door_gaps(world)
    assert len(gaps) == 2  # the task 7 door and the lift door
    for g in gaps:
        assert abs(g - 0.9) < 1e-3


def test_wst_unseen_numbers(worlds):
    world = worlds["wst_unseen"]
    assert {sc.name for sc in world.scenarios} == {"path1", "path2"}
    for sc in world.scenarios:
        assert 4 <= len(sc.subgoals) <= 6
    assert [round(abs(r.incline), 6) for r in world.ramps] == [0.05, 0.05]
    assert any(b.kind == "platform" for b in world.boxes)
    for g in _door_gaps(world):
        assert abs(g - 1.0) < 1e-3
    assert world.max_steps == 2500


# ---------------------------------------------------------------------------------------- the chair fits


def _park(sim):
    pb.resetBasePositionAndOrientation(sim.robot_id, [-100.0, -100.0, 1.0], [0, 0, 0, 1], physicsClientId=sim.client)


def _samples(path, step=0.1):
    n = int(polyline_length(path) / step)
    out = [point_along(path, k * step) for k in range(n + 1)]
    for a, b in zip(path[:-1], path[1:]):  # every vertex, heading along the segment arriving there
        if math.dist(a, b) > 1e-9:
            out.append((b[0], b[1], math.atan2(b[1] - a[1], b[0] - a[0])))
    return out


@pytest.mark.parametrize("name", ["wst_unseen", "real_circuit"])
def test_chair_fits_everywhere_along_the_reference_paths(name, worlds):
    world = worlds[name]
    sim = WheelchairSim(world)
    try:
        for sc in world.scenarios:
            blocked = []
            for x, y, h in _samples(sc.path):
                _park(sim)
                if not sim.pose_is_free(Pose2D(x, y, h)):
                    blocked.append((round(x, 2), round(y, 2), round(math.degrees(h))))
            assert not blocked, f"{name}/{sc.name}: chair blocked at {blocked}"
    finally:
        sim.close()


def _inside(p, box: Box, pad: float) -> bool:
    dx, dy = p[0] - box.center[0], p[1] - box.center[1]
    c, s = math.cos(box.yaw), math.sin(box.yaw)
    return abs(c * dx + s * dy) <= box.size[0] / 2 + pad and abs(-s * dx + c * dy) <= box.size[1] / 2 + pad


def _is_solid(sim, box: Box) -> bool | None:
    """Drive the chair's front 0.1 m into each face of ``box`` in turn (from a spot on the floor) and
    see whether the simulator reports contact on that box. None: no face could be approached."""
    reach = sim.robot.length - sim.robot.rear_overhang  # axle to the front of the chassis
    tried = False
    for k in range(4):
        ang = box.yaw + k * math.pi / 2
        half = box.size[0] / 2 if k % 2 == 0 else box.size[1] / 2
        d = (math.cos(ang), math.sin(ang))
        ax = box.center[0] + d[0] * (half + reach - 0.1)
        ay = box.center[1] + d[1] * (half + reach - 0.1)
        if abs(sim.ground_height(ax, ay)) > 0.01:  # not on the floor: the chair would sit on something
            continue
        tried = True
        _park(sim)
        sim.pose_is_free(Pose2D(ax, ay, ang + math.pi))  # places the chair there
        for body in sim.built.obstacle_ids:
            for cp in pb.getClosestPoints(sim.robot_id, body, 0.0, linkIndexA=-1, physicsClientId=sim.client):
                if _inside(cp[6], box, 0.02):
                    return True
    return None if not tried else False


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_every_wall_and_box_is_solid_in_the_simulator(name, worlds):
    """Every wall, door jamb and box of the world file is an obstacle in the simulator: nothing of
    the geometry is lost on the way into PyBullet."""
    world = worlds[name]
    sim = WheelchairSim(world)
    try:
        solid = [wall_box(w) for w in world.walls] + [b for b in world.boxes if b.kind in ("box", "jamb")]
        results = [(b, _is_solid(sim, b)) for b in solid]
        missing = [(b.kind, tuple(round(v, 2) for v in b.center)) for b, ok in results if ok is False]
        assert not missing, f"{name}: {len(missing)} of {len(solid)} elements are not solid in the simulator: {missing}"
        assert sum(ok is True for _, ok in results) >= 0.9 * len(solid)
    finally:
        sim.close()


@pytest.mark.parametrize("side,offset,centre", [("-x", -0.2, (-1.05, -0.2)), ("+x", 0.3, (1.05, 0.3)),
                                                 ("-y", 0.4, (0.4, -0.8)), ("+y", -0.1, (-0.1, 0.8)), ("-x", 0.0, (-1.05, 0.0))])
def test_lift_door_offset_moves_the_door_along_its_wall(side, offset, centre):
    """lifts[].door_offset: the door's centre moves along its wall in the lift's frame (y for the +-x
    sides, x for the +-y sides), still 0.9 m clear; a door that no longer fits in the wall is refused."""
    from wcrl.sim.world import WorldFileError, parse_world

    lift = {"center": [0.0, 0.0], "size": [2.0, 1.5], "door_side": side, "door_width": 0.9, "door_offset": offset}
    world = parse_world({"name": "lift", "bounds": [-3, -3, 3, 3], "lifts": [lift],
                         "scenarios": [{"name": "s", "start": {"x": -2.5, "y": 0.0, "yaw_deg": 0}, "subgoals": [[0.0, 0.0]]}]})
    jambs = [b for b in world.boxes if b.kind == "jamb"]
    assert math.dist(tuple(np.mean([j.center for j in jambs], axis=0)), centre) < 1e-9  # walls 0.1 m: hx 1.05, hy 0.8
    assert abs(_door_gaps(world)[0] - 0.9) < 1e-3
    with pytest.raises(WorldFileError, match="does not fit"):
        parse_world({"name": "lift", "bounds": [-3, -3, 3, 3], "lifts": [lift | {"door_offset": 0.8}],
                     "scenarios": [{"name": "s", "start": {"x": -2.5, "y": 0.0, "yaw_deg": 0}, "subgoals": [[0.0, 0.0]]}]})

