"""Scenario segments ``<scenario>_from<k>`` (wcrl/sim/segments.py): a scenario from its k-th subgoal on."""
from __future__ import annotations

import math

import pytest

from wcrl.config import compose
from wcrl.geometry import wrap_angle
from wcrl.sim.world import load_world


@pytest.fixture(scope="module")
def wst():
    return load_world("wst_train")


@pytest.mark.parametrize("name", ["sc2", "sc1"])
def test_segments_start_at_the_hand_over_to_their_first_goal(wst, name):
    base = wst.scenario(name)
    n = len(base.subgoals)
    for k in range(2, n + 1):
        seg = wst.scenario(f"{name}_from{k}")
        assert seg.name == f"{name}_from{k}" and not seg.train
        assert seg.subgoals == base.subgoals[k - 1:] and seg.tasks == base.tasks[k - 1:]
        prev = base.subgoals[k - 2]
        start = (seg.start.x, seg.start.y)
        # goal_radius before the previous subgoal, on the path, heading to it
        assert math.dist(start, prev) == pytest.approx(wst.goal_radius, abs=0.01)
        assert seg.path[0] == pytest.approx(start) and tuple(seg.path[1]) == pytest.approx(prev)
        assert abs(wrap_angle(math.atan2(prev[1] - start[1], prev[0] - start[0]) - seg.start.yaw)) < math.radians(10)
        assert tuple(seg.path[-1]) == pytest.approx(base.path[-1])


def test_sc1_round_trip_segments_follow_the_path_in_order(wst):
    # Sc.1 climbs and comes back down the same ramp: subgoal 6 (6.75, 5.7) is reached heading south
    seg = wst.scenario("sc1_from6")
    assert seg.start.yaw == pytest.approx(-math.pi / 2) and seg.start.y > 12.9


def test_bad_segment_names_are_refused_by_name(wst):
    with pytest.raises(KeyError, match="subgoals 1-5"):
        wst.scenario("sc2_from9")
    with pytest.raises(KeyError, match="subgoals 1-5"):
        wst.scenario("sc2_from1")
    with pytest.raises(KeyError, match="has no scenario 'sc7_from2'"):
        wst.scenario("sc7_from2")


@pytest.mark.slow
def test_the_scripted_driver_completes_the_lift_segment(tmp_path):
    from wcrl.drive import drive

    rows = drive(compose("drive", ["drive.scenarios=[sc2_from4]"]), tmp_path)
    assert rows[0]["n_goals"] == 2 and rows[0]["success"] and rows[0]["collisions"] == 0, rows


@pytest.mark.slow
def test_a_segment_evaluates_like_a_scenario(tiny_checkpoint, tmp_path):
    from wcrl.evaluate import evaluate

    cfg = compose("evaluate", [f"checkpoint={tiny_checkpoint}", "world=wst_train", "eval.scenarios=[sc2_from5]",
                               "eval.episodes=1", "eval.max_steps=20", "eval.latency_samples=5"])
    summary = evaluate(cfg, tmp_path)
    rows = summary if isinstance(summary, list) else summary["summary"]
    assert [r["scenario"] for r in rows] == ["sc2_from5"]
    assert "sc2_from5" in (tmp_path / "eval_summary.md").read_text()
