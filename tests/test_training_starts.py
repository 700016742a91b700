"""Sec. 3.5.1 training starts on the track are ones the scripted driver recovers from (wcrl.reproduce.training_starts)."""
from __future__ import annotations

import pytest

from wcrl.drivers import PathFollower
from wcrl.geometry import polyline_length
from wcrl.sim.world import Pose2D


def test_start_at_picks_the_segment_that_holds_the_arc_length():
    f = PathFollower([(0, 0), (2, 0), (2, 3), (0, 3)])
    for s, seg in ((0.0, 0), (1.9, 0), (2.5, 1), (4.99, 1), (5.5, 2), (99.0, 2)):
        f.start_at(s)
        assert f._seg == seg, (s, f._seg)


@pytest.fixture(scope="module")
def track():
    from wcrl.config import compose
    from wcrl.envs import make_env

    env = make_env(compose("train", ["world=wst_train"]), seed=3, num_envs=1)
    yield env.base_env.task, env.base_env.sim
    env.close()


@pytest.mark.slow
def test_sampled_sc2_training_starts_are_recovered(track):
    """Two sampled starts per Sc.2 subgoal; the follower recovers 98 % of them (433 of 440 at seed 0,
    docs/results/training_starts.md), so one miss in ten is allowed: the +-30 degree yaw jitter can face
    a start 0.9 m before a 90 cm door past what the follower's approach recovers."""
    from wcrl.reproduce.training_starts import drive_from

    task, sim = track
    sc2 = task.world.scenario("sc2")
    ends = [(k, pose, drive_from(sim, task, sc2, k, pose, s, 1200))
            for k in range(len(sc2.subgoals)) for pose, s in (task.train_start(sc2, k) for _ in range(2))]
    assert sum(end == "recovered" for _, _, end in ends) >= 9, ends


@pytest.mark.slow
def test_a_start_beside_the_lift_door_axis_is_not_recovered(track):
    """The check can fail: 0.3 m off the 0.9 m lift door's axis, 0.8 m before it, facing the door,
    the follower's approach clips the jamb (0.13 m side clearance)."""
    from wcrl.reproduce.training_starts import drive_from

    task, sim = track
    sc2 = task.world.scenario("sc2")
    pose = Pose2D(12.8, 2.95 + 0.3, 0.0)
    assert sim.pose_is_free(pose)
    path = [tuple(p) for p in sc2.path]
    s = polyline_length(path[:path.index((12.4, 2.95)) + 1]) + 0.4
    assert drive_from(sim, task, sc2, 3, pose, s, 1200) != "recovered"


def test_policy_from_its_training_starts_counts_every_episode(tiny_checkpoint, tmp_path):
    """training_starts --checkpoint: a policy from training resets, grouped by scenario and start subgoal;
    every episode is counted once as reached, crash or other, and the same seed gives the same table."""
    import argparse

    from wcrl.reproduce.training_starts import measure_policy, run_training_starts

    res = measure_policy(str(tiny_checkpoint), "wst_train", episodes=6, seed=1, max_steps=40, num_envs=2)
    rows = [r for by_k in res.values() for r in by_k.values()]
    assert set(res) <= {"sc1", "sc2"} and sum(r["n"] for r in rows) == 6
    assert all(r["reached"] + r["crash"] + r["stuck"] + r["timeout"] == r["n"] for r in rows)
    assert all(1 <= k <= 6 for by_k in res.values() for k in by_k)
    args = argparse.Namespace(checkpoint=str(tiny_checkpoint), world="wst_train", episodes=6, seed=1, max_steps=40,
                              stochastic=False, num_envs=2, out=str(tmp_path))
    assert run_training_starts(args) == res
    text = (tmp_path / "policy_starts.md").read_text()
    assert "| scenario | start subgoal | episodes | reached [95 % CI] | crash | stuck | timeout | closest m |" in text
    assert "All: " in text
    assert all((r["closest"] is None) == (r["reached"] == r["n"]) for r in rows)
    assert all(r["closest"] is None or r["crash"] or r["closest"] >= 0.5 for r in rows)  # never inside the goal radius


def _episode(subgoals, crash=False, terminated=False, steps=5, tilt_deg=0.0):
    import math

    import torch

    from wcrl.eval import Episode

    imu = torch.zeros(steps, 3)
    imu[-1, 1] = math.radians(tilt_deg)
    nxt = {"subgoal_index": torch.tensor(subgoals).reshape(-1, 1), "crash": torch.tensor([False] * (steps - 1) + [crash]),
           "imu": imu, "reward": torch.zeros(steps)}
    return Episode(0, 0, 5, torch.zeros(3), nxt, terminated=terminated, truncated=not terminated)


def test_episode_outcome_tells_stuck_from_timeout_and_crash():
    from wcrl.reproduce.training_starts import episode_outcome

    assert episode_outcome(_episode([2, 2, 2, 3, 3]), 40) == "reached"
    assert episode_outcome(_episode([2] * 5, crash=True, terminated=True), 40) == "crash"
    assert episode_outcome(_episode([2] * 5, terminated=True, tilt_deg=35.0), 40) == "crash"  # overturned
    assert episode_outcome(_episode([2] * 5, terminated=True), 40) == "stuck"  # the stall rule
    assert episode_outcome(_episode([2] * 5), 5) == "timeout"  # truncated at the step limit, still moving


def test_segment_starts_begin_at_the_previous_subgoal():
    """A segment's training starts lie between the previous subgoal and start_goal_clearance before its own
    (Sec. 3.5.1); task.start_at_handover (starts from the previous goal circle's entry) was removed on
    2026-12-24: a command line that sets it fails, a stored config that carries it loads without it."""
    from hydra.errors import ConfigCompositionException

    from wcrl.config import compose
    from wcrl.envs import make_env
    from wcrl.tasks.navigation import TaskConfig

    env = make_env(compose("train", ["world=wst_train"]), seed=0, num_envs=1)
    task = env.base_env.task
    sc2 = task.world.scenario("sc2")
    for k in range(len(sc2.subgoals)):
        lo, hi, s_prev = task._start_range(sc2, k)
        assert lo == s_prev and hi >= lo
    env.close()
    with pytest.raises(ConfigCompositionException):
        compose("train", ["task.start_at_handover=true"])
    stored = TaskConfig.from_mapping({"start_at_handover": True, "start_goal_clearance": 0.8})  # an old run's config
    assert stored.start_goal_clearance == 0.8 and not hasattr(stored, "start_at_handover")

def test_approach_rolls_out_from_poses_on_the_path_around_the_previous_subgoal(tiny_checkpoint, tmp_path):
    """reproduce approach: per arc offset, free poses around the path point that far from the previous
    subgoal's arc; every episode ends once as reached, crash, stuck or timeout; the table is written."""
    import argparse
    import json
    import math

    import numpy as np

    from wcrl.config import compose
    from wcrl.envs import make_env
    from wcrl.geometry import point_along
    from wcrl.reproduce.approach import approach_poses, run_approach

    env = make_env(compose("train", ["world=wst_train"]), seed=0, num_envs=1)
    task = env.base_env.task
    plan = approach_poses(task, "sc2", 4, [-0.4, 0.0], 3, 0.05, 10.0, np.random.default_rng(0))
    sc2 = task.world.scenario("sc2")
    _, _, s_prev = task._start_range(sc2, 3)
    for arc, p in plan.items():
        x, y, h = point_along(list(sc2.path), s_prev + arc)
        assert p["path_pose"][:2] == pytest.approx((x, y), abs=1e-3)
        for pose in p["poses"]:
            assert pose is not None and task.sim.pose_is_free(pose)
            assert math.hypot(pose.x - x, pose.y - y) <= 0.05 + 1e-9
            assert abs(math.degrees(pose.yaw - h)) <= 10 + 1e-9
    assert plan[0.0]["path_pose"][:2] == pytest.approx(sc2.subgoals[2], abs=0.02)  # arc 0: subgoal 9 itself
    with pytest.raises(ValueError, match="subgoals 1..5"):
        approach_poses(task, "sc2", 6, [0.0], 1, 0.0, 0.0, np.random.default_rng(0))
    with pytest.raises(ValueError, match="outside"):
        approach_poses(task, "sc2", 4, [99.0], 1, 0.0, 0.0, np.random.default_rng(0))
    env.close()

    args = argparse.Namespace(checkpoint=str(tiny_checkpoint), world="wst_train", scenario="sc2", subgoal=4,
                              arcs=[-0.4, 1.2], episodes=2, lateral=0.05, yaw=10.0, max_steps=30, seed=0,
                              stochastic=False, out=str(tmp_path))
    m = run_approach(args)
    assert m["segment"] == "sc2_from4" and m["goal"] == pytest.approx(sc2.subgoals[3])
    first = run_approach(argparse.Namespace(**{**vars(args), "subgoal": 1, "arcs": [0.0], "out": str(tmp_path / "first")}))
    assert first["segment"] == "sc2" and first["goal"] == pytest.approx(sc2.subgoals[0])  # from the scenario's start
    assert first["rows"][0.0]["path_pose"][:2] == pytest.approx((sc2.start.x, sc2.start.y), abs=1e-3)
    for r in m["rows"].values():
        assert r["n"] + r["no_free_pose"] == 2
        assert r["reached"] + r["crash"] + r["stuck"] + r["timeout"] == r["n"]
    text = (tmp_path / "approach.md").read_text()
    assert "| arc (m) | path pose (x, y, heading) | episodes | reached [95 % CI] |" in text and "| -0.4 |" in text
    assert json.loads((tmp_path / "approach.json").read_text())["segment"] == "sc2_from4"
