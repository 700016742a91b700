"""task.start_sampling=failure (wcrl/tasks/start_priority.py): training starts drawn per segment by its
recent failure rate, shared by the chairs of a batched env."""
import numpy as np
import pytest

from wcrl.tasks.start_priority import SegmentPriority


def test_failing_segments_are_drawn_more_and_a_solved_track_is_drawn_uniformly():
    p = SegmentPriority(mix=0.5, window=4)
    keys = ["a", "b", "c", "d"]
    assert np.allclose(p.probabilities(keys), 0.25)  # nothing measured: every segment counts as failing
    for _ in range(4):
        p.record("a", True)
        p.record("b", True)
        p.record("c", True)
    p.record("d", False)
    # f = (0, 0, 0, 1): d gets the whole prioritised half, the uniform half is shared
    assert np.allclose(p.probabilities(keys), [0.125, 0.125, 0.125, 0.625])
    p.record("c", False)  # window 4: c's last outcomes are T, T, T, F
    assert p.failure("c") == pytest.approx(0.25)
    probs = p.probabilities(keys)
    assert probs.sum() == pytest.approx(1.0) and probs[3] > probs[2] > probs[0] == probs[1]
    for _ in range(4):
        p.record("c", True)
        p.record("d", True)
    assert np.allclose(p.probabilities(keys), 0.25)
    assert p.table()["d"] == (4, 0.0)


def test_the_failure_rates_are_reported_every_so_many_outcomes(capsys):
    p = SegmentPriority(mix=0.5, window=4, report_every=3)
    p.record(("wst_train", "sc2", 3), False)
    p.record(("wst_train", "sc1", 0), True)
    assert capsys.readouterr().out == ""
    p.record(("wst_train", "sc2", 3), False)
    out = capsys.readouterr().out
    assert "after 3 segment attempts" in out and "sc2/3: 1.00" in out and "sc1/0: 0.00" in out


@pytest.mark.parametrize("mix, window, name", [(1.5, 20, "start_priority_mix"), (float("nan"), 20, "start_priority_mix"),
                                               (0.5, 0, "start_priority_window"), (0.5, 2.5, "start_priority_window")])
def test_bad_priority_options_name_the_option(mix, window, name):
    with pytest.raises(ValueError, match=name):
        SegmentPriority(mix, window)


def test_an_unknown_start_sampling_names_the_option():
    from wcrl.tasks.navigation import TaskConfig

    with pytest.raises(ValueError, match="start_sampling"):
        TaskConfig.from_mapping({"start_sampling": "hardest"})
    assert TaskConfig.from_mapping({}).make_priority() is None  # the default is Sec. 3.5.1's uniform draw


def test_the_chairs_share_the_counts_draw_the_failing_segment_and_count_every_segment_driven():
    from wcrl.config import compose
    from wcrl.envs import make_env

    env = make_env(compose("train", ["world=wst_train", "task.start_sampling=failure", "task.start_priority_mix=0.0"]),
                   seed=0, num_envs=3)
    base = env.base_env
    tasks = base.tasks
    priority = tasks[0].priority
    assert all(t.priority is priority for t in tasks)
    keys = tasks[0]._segment_keys
    assert ("wst_train", "sc2", 3) in keys and len(keys) == 11  # Sc.1's 6 segments and Sc.2's 5
    lift = ("wst_train", "sc2", 3)
    for key in keys:  # every segment solved but the lift's entry
        priority.record(key, key != lift)
    for _ in range(6):
        tasks[1].reset()
        assert (tasks[1].scenario.name, tasks[1].index) == ("sc2", 3) and tasks[1]._counting
    # a reading at the lift's goal counts for the lift's segment; a collision after it against the desk's
    task = tasks[1]
    reading = task.reset()
    priority._outcomes.clear()
    at_lift = dict(reading, true_pose=np.array([15.35, 2.95, 0.0]), contact=np.zeros_like(reading["contact"]),
                   clearance=np.full_like(reading["clearance"], 1.0))
    result = task.step(at_lift)
    assert result.goal_reached and not result.terminated
    assert priority.table() == {lift: (1, 0.0)}
    result = task.step(dict(at_lift, contact=np.ones_like(reading["contact"])))
    assert result.crash and result.terminated
    assert priority.table() == {lift: (1, 0.0), ("wst_train", "sc2", 4): (1, 1.0)}
    priority._outcomes.clear()
    priority._recorded = 0
    # random actions, one rollout: every subgoal reached counts for its segment and every episode that ends
    # short of its last subgoal (crash, stall) counts against the segment it was on
    td = env.rollout(600, break_when_any_done=False)
    done, goal = td["next", "done"].reshape(-1), td["next", "goal_reached"].reshape(-1)
    finished = int((done & goal).sum())  # an episode that ended by reaching its last subgoal
    assert int(done.sum()) >= 1
    assert priority._recorded == int(goal.sum()) + int(done.sum()) - finished
    env.close()
