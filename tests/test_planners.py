"""The DWA / A* planner baseline (issue 5): occupancy grid, A*, DWA, the run_planner job."""
from __future__ import annotations

from dataclasses import fields

import numpy as np
import pytest
import torch
import yaml

from wcrl.baselines.astar import NoPathError, astar, octile_distance
from wcrl.baselines.dwa import DWA, DWAConfig, DWAPlanner, footprint_points
from wcrl.baselines.occupancy import OccupancyGrid, distance_transform, occupancy_grid
from wcrl.sim.robot import RobotParams
from wcrl.sim.world import load_world, parse_world


def small_world() -> dict:
    return {
        "name": "small", "bounds": [0.0, 0.0, 6.0, 4.0], "wall_thickness": 0.1,
        "walls": [[[0.05, 0.05], [5.95, 0.05], [5.95, 3.95], [0.05, 3.95], [0.05, 0.05]]],
        "boxes": [{"center": [1.0, 1.0], "size": [0.4, 0.2, 0.5]}],
        "cylinders": [{"center": [2.5, 3.0], "radius": 0.2}],
        "desks": [{"center": [4.5, 3.0], "size": [1.0, 0.6], "height": 0.75}],
        "ramps": [{"from": [3.0, 1.0], "to": [5.0, 1.0], "width": 1.0, "z_from": 0.0, "z_to": 0.2}],
        "scenarios": [{"name": "s", "start": {"x": 0.5, "y": 2.0}, "subgoals": [[5.0, 2.0]]}],
    }


@pytest.fixture(scope="module")
def wst():
    return load_world("wst_train")


@pytest.fixture(scope="module")
def wst_grid(wst):
    return occupancy_grid(wst, 0.05)


# --------------------------------------------------------------------------- occupancy


def test_distance_transform_is_exact():
    rng = np.random.default_rng(0)
    occ = rng.random((23, 31)) < 0.04
    d = distance_transform(occ, max_cells=100)
    rr, cc = np.nonzero(occ)
    ny, nx = occ.shape
    # brute force, the outside counting as occupied (distance to the border ring)
    for i in range(ny):
        for j in range(nx):
            ref = min(i + 1, ny - i, j + 1, nx - j)
            if len(rr):
                ref = min(ref, float(np.sqrt((rr - i) ** 2 + (cc - j) ** 2).min()))
            assert d[i, j] == pytest.approx(ref, abs=1e-9)
    capped = distance_transform(occ, max_cells=3)
    assert np.allclose(capped, np.minimum(d, 3.0))


def test_small_world_rasterised():
    world = parse_world(small_world())
    g = occupancy_grid(world, 0.05)
    assert g.shape == (80, 120)
    occ = lambda x, y: bool(g.is_occupied([x], [y])[0])  # noqa: E731
    assert occ(0.05, 2.0) and occ(3.0, 0.05)  # walls
    assert occ(1.0, 1.0) and occ(1.15, 1.05) and not occ(1.25, 1.0)  # the 0.4 x 0.2 box
    assert occ(2.5, 3.0) and occ(2.65, 3.0) and not occ(2.75, 3.0)  # the cylinder
    assert occ(4.025, 2.725) and not occ(4.5, 3.0)  # desk leg solid, under the top free (top at 0.71 m)
    assert not occ(4.0, 1.0) and not occ(4.9, 1.0)  # on the ramp: drivable
    assert occ(4.5, 0.525) and occ(4.5, 1.475)  # its sides (0.14 m high there) are drops
    assert not occ(3.05, 0.525)  # near the foot the side is lower than step_height: passable
    assert occ(-1.0, 2.0)  # outside the grid
    assert not occ(0.5, 2.0)
    # clearance: distance to the nearest obstacle's edge (wall inner face at x = 0.1)
    assert float(g.clearance_at([0.5], [2.0])[0]) == pytest.approx(0.4, abs=0.03)
    infl = g.inflated(0.45)
    assert bool(infl.is_occupied([0.5], [2.0])[0]) and not bool(g.inflated(0.3).is_occupied([0.5], [2.0])[0])


def test_wst_train_reference_paths_free_and_walls_occupied(wst, wst_grid):
    g = wst_grid.inflated(0.25)
    for sc in wst.scenarios:
        p = np.asarray(sc.path)
        pts = np.concatenate([a + (b - a) * np.linspace(0, 1, max(2, int(np.linalg.norm(b - a) / 0.02)))[:, None]
                              for a, b in zip(p[:-1], p[1:])])
        assert not g.is_occupied(pts[:, 0], pts[:, 1]).any(), sc.name
    from wcrl.sim.builder import wall_box

    for wall in wst.walls:
        b = wall_box(wall)
        assert bool(wst_grid.is_occupied([b.center[0]], [b.center[1]])[0]), wall
    # the 90 cm door is open, its jambs are solid; the ramp corridor is free across its width
    assert not bool(wst_grid.is_occupied([7.55], [3.85])[0])
    assert bool(wst_grid.is_occupied([7.55], [3.38])[0]) and bool(wst_grid.is_occupied([7.55], [4.32])[0])
    assert not wst_grid.is_occupied(np.linspace(6.08, 7.42, 20), np.full(20, 9.0)).any()


# --------------------------------------------------------------------------- A*


def empty_grid(ny=40, nx=60, res=0.1) -> OccupancyGrid:
    return OccupancyGrid(occupied=np.zeros((ny, nx), bool), resolution=res, origin=(0.0, 0.0))


def test_astar_optimal_on_empty_grid():
    g = empty_grid()
    start, goal = g.cell_to_world(3, 5), g.cell_to_world(30, 50)
    plan = astar(g, (float(start[0]), float(start[1])), (float(goal[0]), float(goal[1])))
    assert plan.length == pytest.approx(octile_distance(27, 45) * 0.1, rel=1e-9)
    assert np.allclose(plan.path[0], [start[0], start[1]]) and np.allclose(plan.path[-1], [goal[0], goal[1]])
    # the path's own steps are 8-connected moves
    steps = np.abs(np.diff(plan.cells, axis=0))
    assert steps.max() <= 1 and (steps.sum(axis=1) >= 1).all()


def test_astar_goes_around_a_wall_and_penalty_keeps_off_it():
    g = empty_grid()
    g.occupied[0:30, 28:31] = True  # a wall from the bottom, gap above row 30
    s, t = (0.55, 0.55), (5.45, 0.55)
    plan = astar(g, s, t)
    r, c = plan.cells[:, 0], plan.cells[:, 1]
    assert not g.occupied[r, c].any()
    assert plan.cells[:, 0].max() >= 30  # went over the top of the wall
    assert plan.length > 2 * 2.95
    pen = astar(g, s, t, obstacle_cost=5.0, cost_radius=0.5)
    assert pen.length >= plan.length - 1e-9
    assert g.clearance_at(pen.path[1:-1, 0], pen.path[1:-1, 1]).min() >= g.clearance_at(plan.path[1:-1, 0], plan.path[1:-1, 1]).min()


def test_astar_no_path_errors():
    g = empty_grid()
    g.occupied[:, 28:31] = True  # a wall across the whole grid
    with pytest.raises(NoPathError, match="unreachable"):
        astar(g, (0.55, 0.55), (5.45, 0.55))
    with pytest.raises(NoPathError, match="goal .* blocked"):
        astar(g, (0.55, 0.55), (2.95, 2.0), snap_radius=0.05)
    # a blocked start within the snap radius is moved to the nearest free cell
    plan = astar(g, (2.75, 1.0), (0.55, 1.0), snap_radius=0.3)
    assert np.allclose(plan.path[0], [2.75, 1.0]) and plan.path[1][0] < 2.8


def test_astar_on_wst_train(wst, wst_grid):
    g = wst_grid.inflated(0.40)
    sc = wst.scenario("sc2")
    prev = (sc.start.x, sc.start.y)
    for goal in sc.subgoals:
        plan = astar(g, prev, goal, obstacle_cost=3.0, cost_radius=0.8, clearance_map=wst_grid)
        assert wst_grid.clearance_at(plan.path[:, 0], plan.path[:, 1]).min() > 0.4
        prev = goal


# --------------------------------------------------------------------------- DWA


def test_dwa_config_mirrors_yaml():
    from importlib import resources

    conf = yaml.safe_load((resources.files("wcrl.conf") / "baseline" / "dwa.yaml").read_text())
    assert conf["name"] == "dwa"
    names = {f.name for f in fields(DWAConfig)}
    assert set(conf["dwa"]) == names
    default = DWAConfig()
    for k, v in conf["dwa"].items():
        assert getattr(default, k) == v, k
    with pytest.raises(ValueError, match="unknown dwa option"):
        DWAConfig.from_mapping({"nope": 1})
    with pytest.raises(ValueError, match="v_min"):
        DWAConfig.from_mapping({"v_min": 0.5, "v_max": 0.4})


def test_footprint_points_cover_the_chassis():
    r = RobotParams()
    p = footprint_points(r, 0.05)
    assert p[:, 0].min() == pytest.approx(-r.rear_overhang) and p[:, 0].max() == pytest.approx(r.length - r.rear_overhang)
    assert np.abs(p[:, 1]).max() == pytest.approx(r.width / 2)
    gaps = np.hypot(*np.diff(np.vstack([p, p[:1]]), axis=0).T)
    assert gaps.max() <= 0.05 + 1e-9


def test_dwa_window_respects_limits():
    world = parse_world(small_world())
    g = occupancy_grid(world, 0.05)
    r = RobotParams()
    dwa = DWA(g, r, DWAConfig(), control_period=0.05)
    V, W = dwa.window(0.3, 0.2)
    assert V.min() >= 0.3 - r.max_linear_accel * 0.05 - 1e-9 and V.max() <= 0.3 + r.max_linear_accel * 0.05 + 1e-9
    assert W.min() >= 0.2 - r.max_angular_accel * 0.05 - 1e-9 and W.max() <= 0.2 + r.max_angular_accel * 0.05 + 1e-9
    V, W = dwa.window(r.max_linear_speed, 0.0)
    assert V.max() <= r.max_linear_speed + 1e-12 and V.min() >= 0.0


def test_dwa_open_space_and_facing_a_wall():
    world = parse_world(small_world())
    g = occupancy_grid(world, 0.05)
    r = RobotParams()
    dwa = DWA(g, r, DWAConfig(), control_period=0.05)
    # open floor, target straight ahead: speed up, no turn
    dec = dwa.decide((0.8, 2.0, 0.0), (0.3, 0.0), (2.5, 2.0))
    assert dec.v > 0.3 and abs(dec.w) < 0.15 and dec.admissible > 0
    assert np.all(np.abs(dec.action) <= 1.0) and dec.action[0] == pytest.approx(dec.v / r.max_linear_speed)
    # target to the left: turns left
    dec = dwa.decide((0.8, 2.0, 0.0), (0.0, 0.0), (0.8, 3.5))
    assert dec.w > 0
    # fast toward the wall 0.35 m ahead of the front: cannot go on, brakes
    x = 5.9 - 0.35 - 0.8
    dec = dwa.decide((x, 2.0, 0.0), (0.6, 0.0), (7.0, 2.0))
    assert dec.v < 0.6


@pytest.mark.slow
def test_dwa_drives_wst_sc1_first_subgoals():
    """The planner drives Sc.1 through the 90-degree corridor turn (subgoals 1 and 2) without a
    crash, within a step budget (it reaches them in about 21 s of simulated time)."""
    from wcrl.config import compose
    from wcrl.envs import make_env

    cfg = compose("planner", ["planner.scenarios=[sc1]"])
    env = make_env(cfg)
    base = env.base_env
    world = base.world
    planner = DWAPlanner(world, world.scenario("sc1").subgoals, dict(cfg.baseline.dwa), base.sim.robot)
    base.set_scenario("sc1")
    td = env.reset()
    crashed, steps = False, 0
    while int(td["subgoal_index"]) < 2 and steps < 650:
        a = planner.act(td["true_pose"].numpy(), velocity=td["velocity"].numpy(), subgoal_index=int(td["subgoal_index"]))
        assert a.shape == (2,) and np.all(np.abs(a) <= 1.0)
        td.set("action", torch.as_tensor(a, dtype=torch.float32))
        td = env.step(td)["next"]
        steps += 1
        crashed |= bool(td["crash"])
        if bool(td["done"]):
            break
    env.close()
    assert not crashed
    assert int(td["subgoal_index"]) >= 2, f"reached {int(td['subgoal_index'])} subgoals in {steps} steps"
    assert len(planner.plans) >= 2 and all(p["ok"] for p in planner.plans)


@pytest.mark.slow
def test_run_planner_writes_tables(tmp_path):
    from wcrl.baselines.run_planner import run
    from wcrl.config import compose

    cfg = compose("planner", ["planner.scenarios=[sc1]", "planner.max_steps=30"])
    res = run(cfg, tmp_path)
    for f in ("eval_summary.csv", "eval_summary.md", "eval_summary.json", "eval_episodes.csv", "trajectories.png", "planner_info.json"):
        assert (tmp_path / f).exists(), f
    assert res["episodes"][0]["end"] == "max_steps" and res["episodes"][0]["collisions"] == 0
    lat = res["latency"]
    assert lat["decisions"] == 30 and 0 < lat["p50_ms"] <= lat["p99_ms"]
    assert "DWA" in (tmp_path / "eval_summary.md").read_text()


@pytest.mark.parametrize("world", ["procedural", "arena"])
def test_run_planner_refuses_worlds_without_fixed_scenarios(tmp_path, world):
    """A generated building or the arena has random goals and no map the planner could be built on
    before the episode: refused by name, nothing written."""
    from wcrl.baselines.run_planner import run
    from wcrl.config import compose

    cfg = compose("planner", [f"world={world}"])
    with pytest.raises(ValueError, match="fixed-scenario worlds"):
        run(cfg, tmp_path)
    assert not (tmp_path / "eval_summary.md").exists()
