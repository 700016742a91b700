"""Reward pieces against Eq. 3.18-3.21 (Table 3.1, errata of THESIS_NOTES 3) and Eq. 4.13-4.14."""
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
    assert CFG.alpha == -0.25 and CFG.d_min == 0.1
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
                expected = 5.0 * (prev_d - d) + r_s + 100.0 - 0.1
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


def test_train_scenario_weights_set_how_often_each_scenario_starts():
    """task.train_scenario_weights: training resets draw scenarios with these weights (left out: 0)."""
    sim = WheelchairSim(_two_scenario_world())
    try:
        counts = {}
        for weights in (None, {"b": 1}, {"a": 1, "b": 3}):
            task = NavigationTask(sim, TaskConfig.from_mapping({"train_scenario_weights": weights}), RewardConfig())
            names = []
            for _ in range(200):
                task.reset()
                names.append(task.scenario.name)
            counts[str(weights)] = names.count("b") / len(names)
        assert 0.35 < counts["None"] < 0.65
        assert counts["{'b': 1}"] == 1.0
        assert 0.65 < counts["{'a': 1, 'b': 3}"] < 0.85
    finally:
        sim.close()


@pytest.mark.parametrize("weights, match", [
    ({"c": 1}, r"names \['c'\], not training scenarios of world 'two'"),
    ({"a": -1}, "finite numbers >= 0"),
    ({"a": 0, "b": 0}, "no scenario a positive weight"),
])
def test_train_scenario_weights_bad_values_are_named(weights, match):
    sim = WheelchairSim(_two_scenario_world())
    try:
        with pytest.raises(ValueError, match=match):
            NavigationTask(sim, TaskConfig.from_mapping({"train_scenario_weights": weights}), RewardConfig())
    finally:
        sim.close()


def _three_subgoal_world():
    return parse_world({
        "name": "three", "bounds": [-3, -3, 9, 3],
        "scenarios": [{"name": "a", "start": {"x": -2.0, "y": 0.0, "yaw_deg": 0},
                       "subgoals": [[1.0, 0.0], [4.0, 0.0], [7.0, 0.0]]},
                      {"name": "b", "start": {"x": -2.0, "y": 0.0, "yaw_deg": 0}, "subgoals": [[2.0, 0.0]]}],
    })


def test_train_subgoal_weights_set_which_subgoal_a_training_start_precedes():
    """task.train_subgoal_weights: within a scenario, the subgoal a training episode starts before."""
    sim = WheelchairSim(_three_subgoal_world())
    try:
        for weights, want in ((None, (0.2, 0.45)), ({"a": [0, 1, 3]}, (0.62, 0.88)), ({"a": [1, 0, 0]}, (0.0, 0.0))):
            cfg = TaskConfig.from_mapping({"train_scenario_weights": {"a": 1}, "train_subgoal_weights": weights})
            task = NavigationTask(sim, cfg, RewardConfig())
            ks = []
            for _ in range(200):
                task.reset()
                ks.append(task.index)
            share = ks.count(2) / len(ks)
            assert want[0] <= share <= want[1], (weights, share)
            if weights and weights["a"][0] == 0:
                assert 0 not in ks
    finally:
        sim.close()


@pytest.mark.parametrize("weights, match", [
    ({"c": [1]}, r"names 'c', not a training scenario of world 'three'"),
    ({"a": [1, 1]}, r"has 2 weights; scenario 'a' of world 'three' has 3 subgoals"),
    ({"a": [1, -1, 0]}, "finite numbers >= 0"),
    ({"a": [0, 0, 0]}, "one > 0"),
    ({"a": 3}, "must be a list of numbers"),
])
def test_train_subgoal_weights_bad_values_are_named(weights, match):
    sim = WheelchairSim(_three_subgoal_world())
    try:
        with pytest.raises(ValueError, match=match):
            NavigationTask(sim, TaskConfig.from_mapping({"train_subgoal_weights": weights}), RewardConfig())
    finally:
        sim.close()


def test_train_scenario_start_p_starts_training_episodes_at_the_scenario_start():
    """task.train_scenario_start_p: that share of training episodes starts at the scenario's start pose
    (moved by the eval jitter), first subgoal; out-of-range values are named."""
    sim = WheelchairSim(_three_subgoal_world())
    try:
        for p, lo, hi in ((0.0, 0.0, 0.12), (0.5, 0.35, 0.65), (1.0, 1.0, 1.0)):
            cfg = TaskConfig.from_mapping({"train_scenario_start_p": p, "eval_start_jitter": 0.05})
            task = NavigationTask(sim, cfg, RewardConfig())
            at_start = 0
            for _ in range(100):
                reading = task.reset()
                x, y = reading["true_pose"][:2]
                start = task.scenario.start
                if task.index == 0 and abs(x - start.x) <= 0.051 and abs(y - start.y) <= 0.051:
                    at_start += 1
            assert lo <= at_start / 100 <= hi, (p, at_start)
        with pytest.raises(ValueError, match=r"train_scenario_start_p must be a probability in \[0, 1\], got 1.5"):
            TaskConfig.from_mapping({"train_scenario_start_p": 1.5})
    finally:
        sim.close()


def test_reward_budget_script_splits_the_scripted_episode_reward():
    """scripts/reward_budget.py: the terms of the scripted driver's Sc.2 episode add up to the env's
    episode reward, for the config's constants and (linearly) for the grid's."""
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location("reward_budget", Path(__file__).resolve().parents[1] / "scripts" / "reward_budget.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = mod.main(["--scenarios", "sc2", "--grid", "5,1", "1,0.25"])["sc2"]
    b, row = out["budget"], out["row"]
    assert row["end"] == "success" and row["goals_reached"] == 5
    assert abs(b["total"] - row["reward"]) < 0.01  # the row rounds to 2 decimals
    assert abs(sum(v for k, v in b.items() if k != "total") - b["total"]) < 1e-6
    assert b["stall"] < 0 and b["danger"] < 0 and b["goals"] == 500.0 and b["crash"] == 0.0
    assert abs(out["grid"][(5.0, 1.0)] - b["total"]) < 1e-6  # the config's own constants
    # l_d and l_s scale their terms only
    assert abs(out["grid"][(1.0, 0.25)] - (b["total"] - 0.8 * (b["progress"] + b["stall"]) - 0.75 * b["danger"])) < 1e-6
    with pytest.raises(SystemExit, match="l_d,l_s pairs"):
        mod.main(["--scenarios", "sc2", "--grid", "5"])


def test_start_before_previous_covers_the_hand_over_states():
    """task.start_before_previous: training starts for subgoal k also inside subgoal k-1's circle (where k
    becomes current in a whole-scenario run); 0 keeps them from k-1 on; a negative distance is refused."""
    sim = WheelchairSim(_three_subgoal_world())
    try:
        for before, lo in ((0.0, 1.0), (0.5, 0.5)):
            cfg = TaskConfig.from_mapping({"train_scenario_weights": {"a": 1}, "train_subgoal_weights": {"a": [0, 1, 0]},
                                           "start_before_previous": before})
            task = NavigationTask(sim, cfg, RewardConfig())
            xs = []
            for _ in range(300):
                xs.append(float(task.reset()["true_pose"][0]))
                assert task.index == 1
            assert min(xs) >= lo - 1e-6 and max(xs) <= 3.0 + 1e-6  # subgoal 0 at x 1, subgoal 1 at x 4, 1 m clearance
            share = sum(x < 1.0 for x in xs) / len(xs)
            assert (share == 0.0) if before == 0 else (0.1 < share < 0.3), (before, share)
    finally:
        sim.close()
    with pytest.raises(ValueError, match="task.start_before_previous must be a distance >= 0 m, got -1"):
        TaskConfig.from_mapping({"start_before_previous": -1})


def test_handover_starts_replay_where_the_chair_reached_the_previous_subgoal():
    """task.handover_start_p: a training episode for subgoal k > 0 may start from a pose where this env's
    chair reached subgoal k-1 in an earlier training episode (pooled, at most handover_pool_size);
    with nothing pooled yet, or p = 0, starts stay on the path; bad values are refused."""
    sim = WheelchairSim(_three_subgoal_world())
    try:
        cfg = TaskConfig.from_mapping({"train_scenario_weights": {"a": 1}, "train_subgoal_weights": {"a": [1, 1, 0]},
                                       "start_lateral_jitter": 0.0, "start_yaw_jitter_deg": 0.0,
                                       "handover_start_p": 1.0, "handover_pool_size": 3})
        task = NavigationTask(sim, cfg, RewardConfig())
        handovers = []
        while len(handovers) < 5:  # drive straight on from subgoal-0 starts until 5 hand-overs to subgoal 1
            before = task.handover_starts
            reading = task.reset()
            assert task.handover_starts == before or task.index == 1  # only subgoal-1 starts come from the pool
            if task.index != 0:
                continue
            for _ in range(400):
                reading = sim.step(np.array([1.0, 0.0]))
                res = task.step(reading)
                if res.goal_reached:
                    handovers.append(tuple(float(v) for v in reading["true_pose"][:3]))
                    break
                assert not res.terminated
        pool = task._handover[("a", 1)]
        assert list(pool) == handovers[-3:]  # the last pool_size hand-overs, nothing else
        assert all(math.dist(h[:2], (1.0, 0.0)) < 0.5 for h in handovers)  # inside subgoal 0's circle
        starts, n0 = [], task.handover_starts
        for _ in range(60):
            reading = task.reset()
            if task.index == 1:
                starts.append(tuple(float(v) for v in reading["true_pose"][:3]))
        assert starts and task.handover_starts - n0 == len(starts)  # p = 1: every subgoal-1 start
        for s in starts:  # each one a pooled pose (the chair settles on reset: cm, not metres)
            assert min(math.dist(s[:2], h[:2]) for h in pool) < 0.02
        # p = 0: path starts only, nothing pooled
        off = NavigationTask(sim, TaskConfig.from_mapping({"train_scenario_weights": {"a": 1}}), RewardConfig())
        for _ in range(3):
            off.reset()
            for _ in range(200):
                if off.step(sim.step(np.array([1.0, 0.0]))).terminated:
                    break
        assert off._handover == {} and off.handover_starts == 0
    finally:
        sim.close()
    with pytest.raises(ValueError, match=r"task.handover_start_p must be a probability in \[0, 1\], got 2"):
        TaskConfig.from_mapping({"handover_start_p": 2})
    with pytest.raises(ValueError, match="task.handover_pool_size must be an integer >= 1, got 0"):
        TaskConfig.from_mapping({"handover_pool_size": 0})


def test_turn_starts_place_the_chair_mid_turn_at_the_paths_turns_in_place():
    """task.turn_start_p: a training start for subgoal k may be placed at a turn in place of the reference
    path inside k's start range (a 180-degree turn drawn as two vertices, as in the lift, counts once),
    heading drawn along the turn; subgoals without such a turn, and p = 0, keep their path starts."""
    world = parse_world({
        "name": "uturn", "bounds": [-4, -3, 5, 3],
        "scenarios": [{"name": "u", "start": {"x": -2.0, "y": 0.0, "yaw_deg": 0},
                       "subgoals": [[2.0, 0.0], [-1.0, 0.3]],
                       "path": [[-2.0, 0.0], [2.0, 0.0], [2.0, 0.08], [-1.0, 0.3]]}],
    })
    sim = WheelchairSim(world)
    try:
        cfg = TaskConfig.from_mapping({"train_subgoal_weights": {"u": [0, 1]}, "turn_start_p": 1.0})
        task = NavigationTask(sim, cfg, RewardConfig())
        sc = world.scenarios[0]
        assert task.path_turns(sc, 0) == []  # the turn lies past subgoal 0's start range
        (x, y, heading_in, total), = task.path_turns(sc, 1)
        assert (x, y, heading_in) == (2.0, 0.0, 0.0)
        assert total == pytest.approx(math.atan2(0.22, -3.0), abs=1e-9)  # 90 + 85.8 deg, counter-clockwise
        yaws = []
        for _ in range(40):
            pose = task.reset()["true_pose"]
            assert task.index == 1 and math.dist(pose[:2], (2.0, 0.0)) < 0.05 * math.sqrt(2) + 0.02
            yaws.append(math.atan2(math.sin(pose[2]), math.cos(pose[2])))
        assert task.turn_starts == 40
        assert all(-0.05 <= a <= total + 0.05 for a in yaws) and min(yaws) < 0.8 and max(yaws) > 2.3  # spread along it
        off = NavigationTask(sim, TaskConfig.from_mapping({"train_subgoal_weights": {"u": [0, 1]}}), RewardConfig())
        xs = [float(off.reset()["true_pose"][0]) for _ in range(20)]
        assert off.turn_starts == 0 and min(xs) < 1.0  # path starts, spread along the way back
    finally:
        sim.close()
    with pytest.raises(ValueError, match=r"task.turn_start_p must be a probability in \[0, 1\], got -0.1"):
        TaskConfig.from_mapping({"turn_start_p": -0.1})
    with pytest.raises(ValueError, match="task.turn_start_min_deg must be in"):
        TaskConfig.from_mapping({"turn_start_min_deg": 0})
    with pytest.raises(ValueError, match="task.turn_start_jitter must be >= 0"):
        TaskConfig.from_mapping({"turn_start_jitter": -1})
