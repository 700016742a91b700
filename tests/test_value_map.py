"""The critic's value over poses (wcrl.reproduce.value_map), the reset at a chosen pose it rests on
(NavigationTask.set_start) and the ground below a pose over a wall (WheelchairSim.ground_height)."""
import math

import numpy as np
import pytest
import torch

from wcrl.config import compose
from wcrl.envs import make_env
from wcrl.reproduce.value_map import ACTION_GRID, _twin_min_q, value_map, value_map_table
from wcrl.sim.world import Pose2D

BASELINE = "policies/baseline/policy.pt"


@pytest.fixture(scope="module")
def env():
    e = make_env(compose("train", ["world=wst_train", "task.reset_mode=eval"]), seed=0, num_envs=1)
    yield e
    e.close()


def test_set_start_resets_there_toward_the_scenarios_goals_and_none_restores_the_start(env):
    base = env.base_env
    base.set_scenario("sc2_from4")
    base.set_start(Pose2D(12.4, 2.95, 0.0))
    td = env.reset()
    x, y, yaw = td["true_pose"].reshape(-1).tolist()
    assert abs(x - 12.4) < 0.02 and abs(y - 2.95) < 0.02 and abs(yaw) < 0.02
    # the goal is the segment's first subgoal, the lift's (15.35, 2.95): 2.95 m straight ahead
    d, bearing = td["goal"].reshape(-1).tolist()
    assert abs(d - 2.95) < 0.05 and abs(bearing) < 0.02
    base.set_start(None)
    start = base.tasks[0].world.scenario("sc2_from4").start
    x, y, _ = env.reset()["true_pose"].reshape(-1).tolist()
    assert math.hypot(x - start.x, y - start.y) < 0.2  # the scenario's start (with the eval jitter) again


def test_set_start_refuses_a_pose_in_a_wall_or_not_finite(env):
    with pytest.raises(ValueError, match="overlaps an obstacle"):
        env.base_env.set_start(Pose2D(13.3, 2.3, 0.0))  # the chair's front in the lift's west wall
    with pytest.raises(ValueError, match="not finite"):
        env.base_env.set_start((12.0, float("nan"), 0.0))
    env.base_env.set_start(None)


def test_a_pose_whose_axle_is_over_a_wall_is_not_free(env):
    # the axle over the lift's west wall (x 13.75-13.85): the chair used to be placed on the wall's top
    sim = env.base_env.sims[0]
    assert not sim.pose_is_free(Pose2D(13.8, 2.3, 0.0))
    assert sim.ground_height(13.8, 2.3) == pytest.approx(0.0, abs=1e-6)
    assert sim.ground_height(6.75, 12.75) == pytest.approx(0.3, abs=0.01)  # the ramp's platform is ground


@pytest.mark.slow
def test_value_map_reads_the_twin_minimum_of_the_critic_and_leaves_walls_blank():
    m = value_map(BASELINE, "sc2_from4", (12.2, 13.1, 2.3, 2.3), step=0.3, heading=0.0)
    assert m["xs"] == [12.2, 12.5, 12.8, 13.1] and m["ys"] == [2.3]
    v, s = m["value"], m["spread"]
    assert v.shape == s.shape == (1, 4)
    assert np.isfinite(v[0, :3]).all() and np.isnan(v[0, 3])  # at 13.1 the chair's front is in the lift's wall
    assert (s[0, :3] >= 0).all() and np.isnan(s[0, 3])
    # the same number from the loss directly
    from wcrl.eval import load_parts
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    envp, parts, _ = load_parts(BASELINE, compose("config", ["world=wst_train"]).world, {"reset_mode": "eval"}, None, seed=0)
    try:
        envp.base_env.set_scenario("sc2_from4")
        envp.base_env.set_start(Pose2D(12.2, 2.3, 0.0))
        td = envp.reset()
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            a = parts.eval_policy(td)["action"].reshape(1, 2)
            q = _twin_min_q(parts.loss, td["observation"], a)
    finally:
        envp.close()
    assert float(q[0]) == pytest.approx(v[0, 0], abs=1e-4)
    text = value_map_table(m, "cmd")
    assert "3 free poses of 4" in text and f"{ACTION_GRID[0]} x {ACTION_GRID[1]}" in text


def test_value_map_refuses_a_critic_without_continuous_q():
    with pytest.raises(ValueError, match="SAC critic"):
        value_map("policies/dqn_wst/policy.pt", "sc2_from4", (12.4, 12.5, 2.95, 2.95), step=0.1, heading=0.0)


def test_value_map_refuses_an_empty_region():
    with pytest.raises(ValueError, match="x0 <= x1"):
        value_map(BASELINE, "sc2_from4", (13.0, 12.0, 2.0, 3.0))
