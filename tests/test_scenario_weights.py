"""``task.scenario_weights``: training resets draw a world's scenarios by weight, ``train: false`` ones
included (the generalist trains on wst_train's ``link``, docs/decisions.md "The link between Sc.1 and Sc.2")."""

from __future__ import annotations

import collections

import pytest

from wcrl.config import compose
from wcrl.envs import make_env
from wcrl.tasks.navigation import TaskConfig


def _task(overrides):
    env = make_env(compose("train", overrides), seed=0, num_envs=1)
    return env, env.base_env.task


def test_default_draw_is_the_thesis_protocol():
    env, task = _task([])
    try:
        assert [s.name for s in task._train_scenarios] == ["sc1", "sc2"] and task._train_p is None
    finally:
        env.close()


def test_weights_draw_the_link_and_its_starts_lie_on_it():
    env, task = _task(["task.scenario_weights={sc1: 1.0, sc2: 1.0, link: 0.5}"])
    try:
        assert [s.name for s in task._train_scenarios] == ["sc1", "sc2", "link"]
        assert task._train_p.tolist() == pytest.approx([0.4, 0.4, 0.2])
        drawn = collections.Counter()
        for _ in range(60):
            env.base_env.task.reset()
            drawn[task.scenario.name] += 1
            if task.scenario.name == "link":
                assert task.subgoals == [(8.85, 5.2)]
        assert drawn["link"] >= 4 and drawn["sc1"] >= 10 and drawn["sc2"] >= 10 and "combined" not in drawn
        link = task.world.scenario("link")
        for _ in range(10):  # corridor B (x 6.0-7.5) or the door's line (y 3.85) to the vestibule
            pose, _ = task.train_start(link, 0)
            assert 6.0 < pose.x < 8.9 and 3.3 < pose.y < 5.9
            assert task.sim.pose_is_free(pose)
    finally:
        env.close()


def test_zero_weight_leaves_a_scenario_out():
    env, task = _task(["task.scenario_weights={sc1: 0.0, link: 1.0}"])
    try:
        assert [s.name for s in task._train_scenarios] == ["link"]
    finally:
        env.close()


def test_bad_weights_are_named():
    with pytest.raises(ValueError, match=r"scenario_weights\['sc1'\] must be a finite number >= 0"):
        TaskConfig.from_mapping({"scenario_weights": {"sc1": -1.0}})
    with pytest.raises(ValueError, match="at least one weight > 0"):
        TaskConfig.from_mapping({"scenario_weights": {"sc1": 0.0}})
    with pytest.raises(ValueError, match="must map scenario names"):
        TaskConfig.from_mapping({"scenario_weights": [1.0]})
    with pytest.raises(ValueError, match=r"names \['lnk'\], not scenarios of world 'wst_train'"):
        _task(["task.scenario_weights={sc1: 1.0, lnk: 0.5}"])
