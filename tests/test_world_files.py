"""Issue 20, world files: hostile files fail fast with one WorldFileError naming the element; geometry is
checked at load (starts and subgoals in free space, paths inside the bounds); the shipped worlds load."""
from __future__ import annotations

import copy
import os
import time

import pytest
import yaml

from wcrl.sim.world import MAX_WORLD_BYTES, WorldFileError, available_worlds, load_world, parse_world

GOOD = {
    "name": "t", "bounds": [-5.0, -5.0, 10.0, 5.0],
    "walls": [[[-1.0, 2.0], [8.0, 2.0]], [[-1.0, -2.0], [8.0, -2.0]]],
    "cylinders": [{"center": [5.0, 0.0], "radius": 0.3}],
    "boxes": [{"center": [2.0, -1.5], "size": [0.4, 0.4, 1.0]}],
    "desks": [{"center": [6.0, 0.0], "size": [1.4, 0.9]}],
    "scenarios": [{"name": "s", "start": {"x": -2.0, "y": 0.0, "yaw_deg": 0}, "subgoals": [[8.0, 0.0]]}],
}


def _good(**changes):
    d = copy.deepcopy(GOOD)
    d.update(changes)
    return d


def _write(tmp_path, text, name="w.yaml"):
    p = tmp_path / name
    (p.write_bytes if isinstance(text, bytes) else p.write_text)(text)
    return p


def _fails(path_or_data, *pieces, seconds=2.0):
    t0 = time.perf_counter()
    with pytest.raises(WorldFileError) as info:
        load_world(path_or_data) if not isinstance(path_or_data, dict) else parse_world(path_or_data, "w.yaml")
    assert time.perf_counter() - t0 < seconds
    msg = str(info.value)
    assert "\n" not in msg
    for p in pieces:
        assert p in msg, f"{p!r} not in {msg!r}"
    return msg


def test_the_good_world_and_the_shipped_worlds_load():
    assert parse_world(_good()).name == "t"
    for name in available_worlds():
        load_world(name)


# ------------------------------------------------------------------------------ hangs
def test_alias_bomb_in_description_or_scenario_name(tmp_path):
    lol = "x0: &a0 [lol, lol, lol, lol, lol, lol, lol, lol, lol]\n"
    lol += "".join(f"x{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]\n" for i in range(1, 9))
    body = yaml.safe_dump(GOOD)
    _fails(_write(tmp_path, body.replace("name: t\n", "name: t\ndescription: *a8\n") + lol, "d.yaml"), "d.yaml", "are not allowed")
    _fails(_write(tmp_path, lol.replace("x0: &a0", "description: &a0") + body.replace("name: s", "name: *a8"), "n.yaml"),
           "n.yaml", "not allowed")


def test_megabytes_of_valid_yaml_are_refused_by_size(tmp_path):
    big = yaml.safe_dump(GOOD) + "labels:\n" + "".join(f"- {{at: [0, 0], text: l{i}}}\n" for i in range(250_000))
    assert len(big) > 7_000_000
    _fails(_write(tmp_path, big), "bytes, more than the", str(MAX_WORLD_BYTES))


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_a_fifo_and_a_device_are_refused(tmp_path):
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)
    _fails(fifo, "fifo.yaml", "not a regular file")
    link = tmp_path / "random.yaml"
    link.symlink_to("/dev/urandom")
    _fails(link, "random.yaml", "not a regular file")


# ------------------------------------------------------------------------------ tracebacks
def test_a_400_digit_coordinate(tmp_path):
    text = yaml.safe_dump(GOOD).replace("- 8.0\n    - 2.0", "- " + "9" * 400 + "\n    - 2.0", 1)
    assert "9" * 400 in text
    _fails(_write(tmp_path, text), "walls[0][1][0]", "within +-10000", "400 digits")


def test_deep_nesting(tmp_path):
    _fails(_write(tmp_path, yaml.safe_dump(GOOD) + "labels: " + "[" * 5000 + "]" * 5000 + "\n"), "w.yaml")
    _fails(_write(tmp_path, yaml.safe_dump(GOOD) + "labels: " + "[" * 40 + "]" * 40 + "\n", "d40.yaml"), "nested deeper")
    deep: list = []
    for _ in range(5000):
        deep = [deep]
    _fails(_good(description=deep), "description")  # an in-memory dict too: no RecursionError


def test_non_utf8_bytes_and_a_directory(tmp_path):
    _fails(_write(tmp_path, yaml.safe_dump(GOOD).encode() + b"description: caf\xe9\n"), "not UTF-8")
    d = tmp_path / "dir.yaml"
    d.mkdir()
    _fails(d, "dir.yaml", "is a directory")


def test_procedural_shapes_not_a_list():
    proc = {"area": [0, 0, 4, 4], "n_obstacles": 1, "size_range": [0.3, 0.5], "min_gap": 1.0, "boundary_margin": 0.5,
            "respawn_every": 1, "n_goals": 1, "goal_min_distance": 0.0, "shapes": 5}
    _fails(_good(procedural=proc), "procedural.shapes", "non-empty list of box/cylinder")
    _fails(_good(procedural={**proc, "shapes": ["box"], "n_obstacles": 10 ** 30}), "procedural.n_obstacles", "[0, 1000]")


@pytest.mark.parametrize("changes, pieces", [
    ({"name": ["a"]}, ["name", "string"]),
    ({"description": {"a": 1}}, ["description", "string"]),
    ({"labels": [{"at": [0, 0], "text": 5}]}, ["labels[0].text"]),
    ({"scenarios": [{"name": 7, "start": {"x": -2.0, "y": 0.0}, "subgoals": [[8.0, 0.0]]}]}, ["scenarios[0].name"]),
    ({"scenarios": [{"name": "s", "start": {"x": -2.0, "y": 0.0}, "subgoals": [[8.0, 0.0]], "tasks": [True]}]},
     ["scenarios[0].tasks"]),
    ({"bounds": [0, 0, 1e300, 1]}, ["bounds[2]", "within"]),
    ({"lifts": [{"center": [0, 0], "size": [2, 2], "door_side": ["x"]}]}, ["lifts[0].door_side"]),
])
def test_wrong_types_are_world_file_errors(changes, pieces):
    _fails(_good(**changes), *pieces)


# ------------------------------------------------------------------------------ accepted silently before
def test_start_pose_inside_a_wall_or_an_obstacle():
    start = lambda x, y, yaw=0: [{"name": "s", "start": {"x": x, "y": y, "yaw_deg": yaw}, "subgoals": [[8.0, 0.0]]}]  # noqa: E731
    _fails(_good(scenarios=start(3.0, 1.9)), "scenarios[0].start", "overlaps the wall from (-1, 2) to (8, 2)")
    _fails(_good(scenarios=start(3.0, 1.8, 90)), "scenarios[0].start")  # the chair's footprint, turned, reaches the wall
    _fails(_good(scenarios=start(4.5, 0.0)), "overlaps the cylinder at (5, 0)")  # its front reaches the cylinder
    _fails(_good(scenarios=start(1.8, -1.4)), "overlaps the box at (2, -1.5)")
    parse_world(_good(scenarios=start(5.7, 0.0)))  # under the desk top, between its legs: free (a desk top is above the chassis)
    _fails(_good(scenarios=start(6.0, 0.2)), "overlaps the desk at (6.675, 0.425)")  # a desk leg
    parse_world(_good(scenarios=start(3.0, 1.6)))  # the side 0.33 m from the wall's centre line: free


def test_subgoal_inside_a_wall_and_path_outside_the_bounds():
    sc = lambda **kw: [{"name": "s", "start": {"x": -2.0, "y": 0.0}, **kw}]  # noqa: E731
    _fails(_good(scenarios=sc(subgoals=[[3.0, 2.0]])), "scenarios[0].subgoals[0]", "inside the wall")
    _fails(_good(scenarios=sc(subgoals=[[5.1, 0.1]])), "scenarios[0].subgoals[0]", "inside the cylinder")
    _fails(_good(scenarios=sc(subgoals=[[8.0, 0.0]], path=[[-2.0, 0.0], [4.0, 9.0], [8.0, 0.0]])),
           "scenarios[0].path[1]", "outside the world bounds")


def test_max_steps_and_duplicate_keys(tmp_path):
    _fails(_good(max_steps=10 ** 30), "max_steps", "at most 10000000", "31 digits")
    _fails(_write(tmp_path, yaml.safe_dump(GOOD) + "name: u\n"), "duplicate key 'name'")
