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
        # then the previous subgoal's vertex: the subgoal itself, or (the lift's) within the goal radius past it
        assert seg.path[0] == pytest.approx(start) and math.dist(seg.path[1], prev) < wst.goal_radius
        assert abs(wrap_angle(math.atan2(prev[1] - start[1], prev[0] - start[0]) - seg.start.yaw)) < math.radians(10)
        assert tuple(seg.path[-1]) == pytest.approx(base.path[-1])


def test_the_lift_turn_fits_where_its_goal_counts_as_reached(wst):
    """Sc.2's lift subgoal lies 0.45 m past the turn spot on the door's axis, so that a chair entering on the
    axis reaches it (0.5 m, Sec. 3.5.1) where the 180-degree turn fits with 0.10 m to spare; on the spot
    itself it counted as reached 0.5 m short, where the turn does not fit at all (docs/decisions.md, "A lift
    the chair can turn in")."""
    import numpy as np

    from wcrl.sim.simulator import WheelchairSim
    from wcrl.sim.turn_window import turn_window

    for name in ("sc2_from5", "combined_from11"):
        seg = wst.scenario(name)
        assert seg.start.x == pytest.approx(14.85, abs=0.01) and seg.start.y == pytest.approx(2.95)
    sim = WheelchairSim(wst)
    try:
        heads = list(np.arange(-10, 184, 8.0)) + [184]
        start = wst.scenario("sc2_from5").start
        assert turn_window(sim, [start.x], [start.y], heads, crash_range=0.05, margin=0.10).all()
        assert not turn_window(sim, [14.4], [2.95], heads, crash_range=0.05).any()  # 0.5 m short of the spot
    finally:
        sim.close()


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
