"""Procedural training worlds (wcrl/sim/generator.py), mixed-world training (train.worlds), the stuck
rule, and the sized lift (issue 16)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from wcrl.baselines.astar import astar
from wcrl.sim.generator import GeneratorConfig, generate_world
from wcrl.sim.simulator import WheelchairSim
from wcrl.sim.world import Pose2D, load_world


@pytest.fixture(scope="module")
def worlds():
    cfg = GeneratorConfig()
    return [generate_world(cfg, np.random.default_rng(seed)) for seed in range(6)]


def test_generated_worlds_are_seeded(worlds):
    again = generate_world(GeneratorConfig(), np.random.default_rng(3))
    assert again.world.boxes == worlds[3].world.boxes and again.world.ramps == worlds[3].world.ramps
    assert worlds[0].world.boxes != worlds[1].world.boxes


def test_generated_worlds_hold_what_the_track_asks_for(worlds):
    """Across a few seeds: ramps of 5-10 %, tables to drive under, pillars, mirrored layouts."""
    ramps = [r for g in worlds for r in g.world.ramps]
    assert ramps and all(0.05 - 1e-9 <= abs(r.incline) <= 0.10 + 1e-9 for r in ramps)
    assert any(b.kind == "desk" and b.z > 0.6 for g in worlds for b in g.world.boxes)  # a top to drive under
    assert any(g.world.cylinders for g in worlds)
    assert any("mirrored" in g.world.description for g in worlds)
    assert not all("mirrored" in g.world.description for g in worlds)


def test_generated_corridors_and_doors_have_the_configured_widths():
    """Corridor clear widths 1.0-2.0 m and doorways 0.9-1.2 m: a 1.0 m corridor / 0.9 m door config
    still lets the inflated chair through (every room reachable), a 0.6 m door is refused."""
    narrow = GeneratorConfig.from_mapping({"corridor_width": [1.0, 1.0], "door_width": [0.9, 0.9], "room_p": 0.6})
    g = generate_world(narrow, np.random.default_rng(0))
    assert g.valid
    with pytest.raises(ValueError, match="door_width"):
        GeneratorConfig.from_mapping({"door_width": [0.6, 0.8]})
    with pytest.raises(ValueError, match="unknown world.generator option"):
        GeneratorConfig.from_mapping({"corridors": 3})
    with pytest.raises(ValueError, match="probability"):
        GeneratorConfig.from_mapping({"room_p": 1.5})


def test_episode_goals_are_reachable_by_astar_and_at_the_configured_distance(worlds):
    g = worlds[0]
    sim = WheelchairSim(g.world)
    try:
        rng = np.random.default_rng(1)
        for _ in range(5):
            sc, pose = g.episode(rng, sim.pose_is_free)
            assert sim.pose_is_free(pose)
            prev = (pose.x, pose.y)
            for goal in sc.subgoals:
                assert 2.0 - 1e-9 <= math.dist(prev, goal) <= 8.0 + 1e-9
                plan = astar(g.inflated, prev, goal)  # raises NoPathError when unreachable
                assert len(plan.path) >= 2
                prev = goal
    finally:
        sim.close()


@pytest.mark.slow
def test_world_mix_gives_each_chair_its_own_world():
    from wcrl.config import compose
    from wcrl.envs import make_env

    cfg = compose("train", ["+experiment=generalist"])
    env = make_env(cfg, num_envs=4, worlds={"procedural": 0.5, "wst_train": 0.5}, seed=3)
    try:
        env.reset()
        names = [t.world_name for t in env.base_env.tasks]
        assert set(names) <= {"procedural", "wst_train"} and len(set(names)) == 2
        procedural = [t for t in env.base_env.tasks if t.world_name == "procedural"]
        assert len({id(t.world) for t in procedural}) == len(procedural)  # a building per chair
        td = env.rand_step(env.reset())
        assert td["next", "observation"].shape == (4, 16)
    finally:
        env.close()


@pytest.mark.slow
def test_stuck_ends_the_episode_with_its_penalty():
    from wcrl.config import compose
    from wcrl.envs import make_env

    cfg = compose("train", ["task.stuck_steps=10"])
    env = make_env(cfg, seed=0)
    try:
        td = env.reset()
        import torch

        for i in range(20):
            td = env.step(td.set("action", torch.zeros(2)))
            if td["next", "done"]:
                break
            td = td["next"]
        assert bool(td["next", "terminated"]) and not bool(td["next", "truncated"])
        assert float(td["next", "reward"]) == pytest.approx(-50.0)
    finally:
        env.close()


@pytest.mark.parametrize("world, at, turn", [
    ("wst_train", (14.9, 2.95), (-10, 184)),   # Sc.2's lift: the 180-degree turn on the door's axis
    ("wst_train", (8.8, 3.78), (0, 90)),       # Sc.2's vestibule turn, on the task 7 door's axis
    ("wst_train", (6.75, 17.9), (90, 270)),    # Sc.1's bay
])
def test_track_turns_in_place_fit_with_a_10cm_margin(world, at, turn):
    """The lift is sized so that the pivot turn fits with 0.10 m to spare under both crash rules
    (contact, a range below crash_range 0.05 m) when the chair enters straight on the door's axis."""
    from wcrl.sim.turn_window import turn_window

    sim = WheelchairSim(load_world(world))
    try:
        heads = list(np.arange(turn[0], turn[1], 8.0)) + [turn[1]]
        assert turn_window(sim, [at[0]], [at[1]], heads, crash_range=0.05, margin=0.10).all()
    finally:
        sim.close()


def test_the_vestibule_turn_fits_on_a_spot_not_a_point():
    """Sc.2's 90-degree turn behind the task 7 door fits with 0.10 m to spare wherever the chair stops
    within 0.3 m along the door's axis and +-0.06 m across it (1.4 m deep, the vestibule fit it at one
    point only: docs/decisions.md "A vestibule the chair can turn in")."""
    from wcrl.sim.turn_window import turn_window

    sim = WheelchairSim(load_world("wst_train"))
    try:
        heads = list(np.arange(0, 90, 8.0)) + [90]
        assert turn_window(sim, [8.5, 8.65, 8.8], [3.79, 3.85, 3.91], heads, crash_range=0.05, margin=0.10).all()
    finally:
        sim.close()


def test_the_desk_goal_lies_straight_out_of_the_lift_and_the_turn_before_it_clears_the_desk():
    """Sc.2's last subgoal (under the desk, Table 3.2 task 11) lies within 3 degrees of the lift door's
    axis seen from the lift's turn spot, so the chair leaves the lift heading for it; the reference path
    from corridor 2 onto the door's axis, with the chassis along it, clears every obstacle (the desk's
    legs) by 0.10 m; and from where the chair is handed the lift's goal the straight line to it runs
    through the door (docs/decisions.md "A desk on the lift's exit axis"). On the old desk the goal lay
    28 degrees off the axis."""
    world = load_world("wst_train")
    for name in ("sc2", "combined"):
        goal = world.scenario(name).subgoals[-1]
        bearing = math.degrees(math.atan2(goal[1] - 2.95, goal[0] - 14.9))  # from the turn spot (14.9, 2.95)
        assert abs(abs(bearing) - 180.0) < 3.0, (name, goal, bearing)
    path = [tuple(p) for p in world.scenario("sc2").path]
    i, j = path.index((10.45, 5.8)), path.index((12.4, 2.95))
    sim = WheelchairSim(world)
    try:
        for a, b in zip(path[i:j], path[i + 1:j + 1]):
            yaw = math.atan2(b[1] - a[1], b[0] - a[0])
            for t in np.linspace(0.0, 1.0, 5):
                pose = Pose2D(a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), yaw)
                assert sim.pose_is_free(pose, margin=0.10), pose
    finally:
        sim.close()
    # where the chair is handed the lift's goal (0.5 m before subgoal 9), the straight line to it crosses
    # the door (x 13.8) within 0.10 m of the axis: 0.13 m of side clearance (0.38 m off with subgoal 9
    # at the turn's end north of the desk, 0.2 m with the old desk's)
    start, lift_goal = world.scenario("sc2_from4").start, world.scenario("sc2").subgoals[3]
    t = (13.8 - start.x) / (lift_goal[0] - start.x)
    assert abs(start.y + t * (lift_goal[1] - start.y) - 2.95) < 0.10, start
    old = load_world("wst_train_tight").scenario("sc2").subgoals[-1]
    assert abs(math.degrees(math.atan2(old[1] - 2.95, old[0] - 14.9))) < 155  # the old desk: 28 degrees off


def test_the_tight_lift_does_not_fit_the_turn_on_its_axis():
    from wcrl.sim.turn_window import turn_window

    sim = WheelchairSim(load_world("wst_train_tight"))
    try:
        heads = list(np.arange(-10, 184, 8.0)) + [184]
        assert not turn_window(sim, [14.8], [2.95], heads, crash_range=0.05).any()
    finally:
        sim.close()


@pytest.mark.slow
def test_default_layouts_are_valid_and_every_doorway_passes_the_inflated_chair():
    """150 default layouts: every room and junction connected on the 0.34 m-inflated grid (0.9 m
    doors stay open; with 0.4 m they closed and 130 of 150 layouts were refused)."""
    from wcrl.sim.generator import GeneratedWorld, _layout

    cfg, rng = GeneratorConfig(), np.random.default_rng(123)
    valid = 0
    for _ in range(150):
        world, rects = _layout(cfg, rng)
        valid += GeneratedWorld(world, rects, cfg).valid
    assert valid >= 147


@pytest.mark.slow
def test_a_generator_without_valid_layouts_keeps_the_chair_in_its_world():
    from wcrl.sim.world import load_world
    from wcrl.tasks.navigation import NavigationTask, TaskConfig, WorldMix

    impossible = GeneratorConfig.from_mapping({"inflate": 2.9})  # no room or corridor is wide enough
    sim = WheelchairSim(load_world("wst_train"))
    try:
        task = NavigationTask(sim, TaskConfig(), None, WorldMix([("procedural", 1.0, impossible)], 1))
        with pytest.warns(RuntimeWarning, match="no valid layout"):
            task.reset()
        assert task.world.name == "wst_train"
    finally:
        sim.close()


def test_open_halls_reach_past_the_sonar_range():
    """``open_hall_p``: a building's 2 x 2-cell open hall holds free space farther than the sonars'
    3 m from every obstacle (the chair sees nothing in range, as in the empty hall; the grid's clearance
    map stops counting at 3 m); without it no generated building does (a whole-cell hall is 4.3 m across)."""
    def widest(p, seed):
        cfg = GeneratorConfig.from_mapping({"open_hall_p": p})
        return float(generate_world(cfg, np.random.default_rng(seed)).grid.clearance.max())

    assert all(widest(1.0, seed) >= 3.0 - 1e-6 for seed in range(3))
    assert all(widest(0.0, seed) < 2.5 for seed in range(3))
    with pytest.raises(ValueError, match="open_hall_p"):
        GeneratorConfig.from_mapping({"open_hall_p": -0.1})
