"""Reward pieces against Eq. 3.18-3.21 (Table 3.1, errata of docs/thesis_notes.md §3) and Eq. 4.13-4.14."""
from __future__ import annotations

import math

import numpy as np
import pytest

from wcrl.sim.simulator import WheelchairSim
from wcrl.sim.world import parse_world
from wcrl.tasks.navigation import NavigationTask, TaskConfig
from wcrl.tasks.rewards import (
    RewardConfig,
    autonomous_reward,
    distance_reward,
    sensor_reward,
    shared_control_reward,
)

CFG = RewardConfig()
FAR = 3.0  # a range outside both danger zones


def test_table_3_1_defaults():
    assert CFG.alpha == -0.05 and CFG.d_min == 0.1  # Table 3.1 prints alpha -0.25 (conf/task/autonomous.yaml, docs/decisions.md)
    assert CFG.beta1 == -0.25 and CFG.beta2 == -0.125
    assert CFG.goal_reward == 100.0 and CFG.time_penalty == -0.1 and CFG.crash_reward == -100.0


# ---------------------------------------------------------------- r_d, Eq. 3.19
def test_distance_reward_progress_gives_minus_delta():
    assert distance_reward(-0.03, None, CFG) == pytest.approx(0.03)
    assert distance_reward(-0.03, -0.5, CFG) == pytest.approx(0.03)  # window progress large enough


def test_distance_reward_moving_away_gives_zero():
    assert distance_reward(0.02, None, CFG) == 0.0
    assert distance_reward(0.02, 0.4, CFG) == 0.0
    assert distance_reward(0.0, None, CFG) == 0.0


def test_distance_reward_not_moving_branch():
    # |window progress| < d_min -> alpha, whatever the last step did
    assert distance_reward(-0.03, 0.05, CFG) == CFG.alpha
    assert distance_reward(0.01, -0.099, CFG) == CFG.alpha
    assert distance_reward(0.0, 0.0, CFG) == CFG.alpha
    # at or beyond d_min the branch does not apply
    assert distance_reward(-0.03, -0.1, CFG) == pytest.approx(0.03)
    assert distance_reward(0.01, 0.15, CFG) == 0.0
    # before the window is full (None) the branch is off
    assert distance_reward(0.0, None, CFG) == 0.0


def test_distance_reward_custom_alpha_and_dmin():
    cfg = RewardConfig(alpha=-1.0, d_min=0.5)
    assert distance_reward(-0.02, 0.3, cfg) == -1.0
    assert distance_reward(-0.02, -0.6, cfg) == pytest.approx(0.02)


# ---------------------------------------------------------------- r_s, Eq. 3.20
def test_sensor_reward_danger_zones():
    s = CFG.s_min
    assert sensor_reward(1.5 * s - 1e-6, CFG) == CFG.beta1
    assert sensor_reward(0.1, CFG) == CFG.beta1
    assert sensor_reward(1.5 * s, CFG) == CFG.beta2  # boundary: strictly below 1.5 s_min for beta1
    assert sensor_reward(2.5 * s - 1e-6, CFG) == CFG.beta2
    assert sensor_reward(2.5 * s, CFG) == 0.0
    assert sensor_reward(FAR, CFG) == 0.0


def test_sensor_reward_follows_s_min():
    cfg = RewardConfig(s_min=0.5)  # the printed value of the thesis
    assert sensor_reward(0.74, cfg) == cfg.beta1
    assert sensor_reward(0.76, cfg) == cfg.beta2
    assert sensor_reward(1.24, cfg) == cfg.beta2
    assert sensor_reward(1.26, cfg) == 0.0


# ---------------------------------------------------------------- Eq. 3.18 total
def test_autonomous_reward_time_penalty_every_step():
    # moving away, no danger, no goal: just t_p
    assert autonomous_reward(0.01, None, FAR, False, False, CFG) == pytest.approx(-0.1)
    assert autonomous_reward(0.0, 1.0, FAR, False, False, CFG) == pytest.approx(-0.1)


def test_autonomous_reward_sum_by_hand():
    cfg = RewardConfig(l_d=5.0, l_s=2.0, l_g=0.5)
    # progress 0.03 (window ok), in the outer danger zone, no goal
    expected = 5.0 * 0.03 + 2.0 * cfg.beta2 + 0.0 - 0.1
    assert autonomous_reward(-0.03, -0.4, 0.5, False, False, cfg) == pytest.approx(expected)
    # not moving, inner danger zone
    expected = 5.0 * cfg.alpha + 2.0 * cfg.beta1 - 0.1
    assert autonomous_reward(-0.001, 0.02, 0.2, False, False, cfg) == pytest.approx(expected)


def test_autonomous_reward_goal_gives_100_lg():
    got = autonomous_reward(-0.02, None, FAR, True, False, CFG)
    assert got == pytest.approx(CFG.l_d * 0.02 + CFG.l_g * 100.0 - 0.1)
    cfg = RewardConfig(l_g=2.0)
    assert autonomous_reward(-0.02, None, FAR, True, False, cfg) == pytest.approx(cfg.l_d * 0.02 + 200.0 - 0.1)


@pytest.mark.parametrize(
    "delta, window, rng, goal",
    [(-0.03, None, FAR, False), (0.0, 0.0, 0.1, False), (-0.03, -0.5, 0.5, True), (0.05, 0.5, 0.01, False)],
)
def test_autonomous_reward_crash_is_exactly_minus_100(delta, window, rng, goal):
    assert autonomous_reward(delta, window, rng, goal, True, CFG) == -100.0
    assert autonomous_reward(delta, window, rng, goal, True, RewardConfig(l_d=9, l_s=3, l_g=7)) == -100.0


# ---------------------------------------------------------------- shared control, Eq. 4.13-4.14
@pytest.mark.parametrize("min_range, v", [(0.25, 0.0), (0.1, 0.5), (1.0, 1.0), (3.0, -0.3)])
def test_shared_control_reward_by_hand(min_range, v):
    c = CFG
    expected = c.survival + c.l_p * math.exp(-c.k * (min_range - c.min_safety_range)) + c.l_v * v
    assert shared_control_reward(min_range, v, False, c) == pytest.approx(expected)


def test_shared_control_reward_numbers():
    cfg = RewardConfig(survival=0.2, l_p=-1.0, k=2.0, min_safety_range=0.3, l_v=0.5)
    # at the safety range r_p = 1
    assert shared_control_reward(0.3, 0.0, False, cfg) == pytest.approx(0.2 - 1.0)
    # 0.8 m: r_p = exp(-1)
    assert shared_control_reward(0.8, 0.6, False, cfg) == pytest.approx(0.2 - math.exp(-1.0) + 0.3)
    # proximity penalty grows as the chair gets closer
    assert shared_control_reward(0.2, 0.5, False, cfg) < shared_control_reward(0.5, 0.5, False, cfg)
    # faster forward is better
    assert shared_control_reward(1.0, 1.0, False, cfg) > shared_control_reward(1.0, 0.2, False, cfg)
    assert shared_control_reward(0.8, 0.6, True, cfg) == cfg.crash_reward == -100.0


# ---------------------------------------------------------------- through NavigationTask
def _line_world(subgoals):
    return parse_world({
        "name": "line", "bounds": [-3, -3, 6, 3],
        "scenarios": [{"name": "s", "start": {"x": -2.0, "y": 0.0, "yaw_deg": 0}, "subgoals": subgoals}],
    })


def test_navigation_task_last_subgoal_terminates_with_goal_reward():
    subgoals = [[-1.4, 0.0], [-0.7, 0.0]]  # 0.6 m and 1.3 m ahead of the start
    sim = WheelchairSim(_line_world(subgoals))
    try:
        task = NavigationTask(sim, TaskConfig(reset_mode="eval"), RewardConfig())
        reading = task.reset()
        assert task.index == 0
        prev_d = math.dist(reading["true_pose"][:2], subgoals[0])
        reached = []
        for step in range(200):
            reading = sim.step(np.array([1.0, 0.0]))
            goal_before = task.current_goal
            d = math.dist(reading["true_pose"][:2], goal_before)
            res = task.step(reading)
            assert not res.crash
            if res.goal_reached:
                # goal reward included: l_d * progress + l_s * r_s + l_g * 100 + t_p
                r_s = sensor_reward(res.clearance, task.reward_cfg)
                expected = 5.0 * (prev_d - d) + task.reward_cfg.l_s * r_s + 100.0 - 0.1
                assert res.reward == pytest.approx(expected, abs=1e-9)
                assert res.reward > 99.0
                reached.append((step, res.subgoal_index, res.terminated))
                if res.terminated:
                    break
                prev_d = math.dist(reading["true_pose"][:2], task.current_goal)
            else:
                assert res.reward < 1.0 and not res.terminated
                prev_d = d
        assert [r[1:] for r in reached] == [(1, False), (2, True)]
        assert res.subgoal_index == len(subgoals)
        assert res.terminated and not res.truncated
        # the first goal was reached once the chair came within 0.5 m of it
        assert reached[0][0] < reached[1][0]
    finally:
        sim.close()


def _two_scenario_world():
    start = {"x": -2.0, "y": 0.0, "yaw_deg": 0}
    return parse_world({
        "name": "two", "bounds": [-3, -3, 6, 3],
        "scenarios": [{"name": "a", "start": start, "subgoals": [[1.0, 0.0]]},
                      {"name": "b", "start": start, "subgoals": [[2.0, 0.0]]}],
    })


def _three_subgoal_world():
    return parse_world({
        "name": "three", "bounds": [-3, -3, 9, 3],
        "scenarios": [{"name": "a", "start": {"x": -2.0, "y": 0.0, "yaw_deg": 0},
                       "subgoals": [[1.0, 0.0], [4.0, 0.0], [7.0, 0.0]]},
                      {"name": "b", "start": {"x": -2.0, "y": 0.0, "yaw_deg": 0}, "subgoals": [[2.0, 0.0]]}],
    })



def test_the_generalist_recipe_makes_standing_still_cost_a_crash():
    """docs/decisions.md "Stuck ends the episode": -100 in the generalist recipe (stopping was its exit in the
    generated buildings), -50 in the thesis-protocol default and the shared-control task; a chair that stands
    still for task.stuck_steps in the generalist's env ends its episode on that reward."""
    import torch

    from wcrl.config import compose
    from wcrl.envs import make_env

    assert compose("train", []).task.reward.stuck_reward == -50.0
    assert compose("train", ["+experiment=assist"]).task.reward.stuck_reward == -50.0
    cfg = compose("train", ["+experiment=generalist", "train.worlds=null", "world=wst_train", "task.reset_mode=eval"])
    assert cfg.task.reward.stuck_reward == cfg.task.reward.crash_reward == -100.0
    env = make_env(cfg, seed=0)
    try:
        td = env.reset()
        for step in range(cfg.task.stuck_steps + 5):
            td["action"] = torch.zeros(2)
            td = env.step(td)
            if td["next", "done"].item():
                break
            td = td["next"]
        assert td["next", "terminated"].item() and not td["next", "crash"].item()
        assert step == cfg.task.stuck_steps - 1 or step == cfg.task.stuck_steps
        assert td["next", "reward"].item() == pytest.approx(-100.0)
    finally:
        env.close()
