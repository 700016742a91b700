"""Procedural goals a mapless agent can head for (issue 16): each goal's path from the previous one is
at most ``world.generator.max_path_ratio`` times the straight line, measured on the inflated grid."""
import math

import numpy as np
import pytest

from wcrl.baselines.astar import astar
from wcrl.sim.generator import GeneratorConfig, generate_world


@pytest.fixture(scope="module")
def world():
    return generate_world(GeneratorConfig(), np.random.default_rng(2))


@pytest.mark.slow
def test_coarse_path_lengths_match_astar_on_the_inflated_grid(world):
    rng = np.random.default_rng(0)
    cells = world._goal_cells
    pts = np.asarray(world.grid.cell_to_world(cells[:, 0], cells[:, 1])).T
    for _ in range(6):
        i, j = rng.integers(len(pts), size=2)
        a, b = tuple(pts[i]), tuple(pts[j])
        coarse = float(world.path_lengths(a, cells[[j]])[0])
        exact = astar(world.inflated, a, b).length
        assert math.isfinite(coarse)
        assert abs(coarse - exact) <= 0.15 * exact + 0.5, (a, b, coarse, exact)


@pytest.mark.slow
def test_episode_goals_go_round_a_corner_at_most(world):
    rng = np.random.default_rng(1)
    ratio = GeneratorConfig().max_path_ratio
    for _ in range(8):
        sc, pose = world.episode(rng, lambda p: True)
        prev = (pose.x, pose.y)
        for goal in sc.subgoals:
            d = math.dist(prev, goal)
            assert astar(world.inflated, prev, goal).length <= ratio * d + 0.15 * d + 0.5
            prev = goal


def test_without_the_path_rule_some_goals_lie_behind_walls(world):
    """The rule matters: straight-line goals 2-8 m away include ones whose path is much longer."""
    rng = np.random.default_rng(3)
    cells = world._goal_cells
    pts = np.asarray(world.grid.cell_to_world(cells[:, 0], cells[:, 1])).T
    ratios = []
    for _ in range(10):
        a = pts[rng.integers(len(pts))]
        d = np.hypot(*(pts - a).T)
        near = (d >= 2) & (d <= 8)
        ratios += list(world.path_lengths(tuple(a), cells[near]) / d[near])
    assert max(ratios) > 2.0


def test_max_path_ratio_below_one_is_refused():
    with pytest.raises(ValueError, match="max_path_ratio"):
        GeneratorConfig.from_mapping({"max_path_ratio": 0.9})


def test_episodes_start_where_the_turn_in_place_fits(world):
    """Any heading, but only where the 0.86 m sweep of a turn in place is clear (a start across a 1.2 m
    corridor can neither turn nor drive on)."""
    rng = np.random.default_rng(4)
    need = GeneratorConfig().start_clearance
    assert need > math.hypot(1.10 - 0.30, 0.64 / 2)  # front corners about the axle (conf/robot)
    for _ in range(10):
        _, pose = world.episode(rng, lambda p: True)
        r, c = world._cell(pose.x, pose.y)
        assert world.grid.clearance[r, c] >= need
