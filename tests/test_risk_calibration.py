"""``python -m wcrl.reproduce risk_calibration`` (:mod:`wcrl.reproduce.risk_calibration`): the crash labels,
the choice rule and a short measurement (docs/decisions.md "A risk that flags what crashes")."""
import math

import numpy as np
import pytest


def test_crash_labels_mark_the_steps_before_a_crash_and_the_safe_ones():
    from wcrl.reproduce.risk_calibration import crash_labels

    # env 0: an episode that crashes at t=5, then one that times out at t=9; env 1: never ends
    crash = np.zeros((2, 12), bool)
    done = np.zeros((2, 12), bool)
    crash[0, 5] = done[0, 5] = True
    done[0, 9] = True
    before, safe = crash_labels(crash, done, positive=2, negative=4)
    assert before[0].nonzero()[0].tolist() == [4, 5]          # within 2 steps of the crash, the crash step included
    assert safe[0].nonzero()[0].tolist() == [0, 1, 6, 7, 8, 9]   # t=2, 3: neither (a crash within 4 steps)
    # t=10, 11 of env 0 and the last 4 steps of env 1 have too little recorded future
    assert not safe[0, 10:].any() and not before[1].any()
    assert safe[1].nonzero()[0].tolist() == list(range(8))
    with pytest.raises(ValueError, match="positive <= negative"):
        crash_labels(crash, done, positive=3, negative=2)
    with pytest.raises(ValueError, match=r"\[envs, T\]"):
        crash_labels(crash[0], done[0], positive=1, negative=2)


def test_choose_takes_the_best_hit_rate_within_the_false_alarm_bound():
    from wcrl.reproduce.risk_calibration import GRID, choose

    a, b, c = GRID[1], GRID[2], GRID[3]
    results = {
        a: {"u": {"hit": 0.9, "false_alarm": 0.20}, "v": {"hit": 0.9, "false_alarm": 0.01}},   # too many false alarms for u
        b: {"u": {"hit": 0.4, "false_alarm": 0.05}, "v": {"hit": 0.5, "false_alarm": 0.02}},
        c: {"u": {"hit": 0.3, "false_alarm": 0.01}, "v": {"hit": 0.4, "false_alarm": 0.01}},
    }
    assert choose(results, 0.05) is b
    assert choose(results, 0.2) is a
    assert choose(results, 0.001) is None


def test_settings_name_their_training_overrides():
    from wcrl.config import compose
    from wcrl.reproduce.risk_calibration import GRID, Setting

    assert GRID[0].overrides() == ["task.risk.mode=literal", "task.risk.min_safety_range=0.1"]
    s = Setting("footprint", 0.25, 0.05, 0.05)
    assert s in GRID and "horizon 0.25 s" in s.name
    cfg = compose("train", ["+experiment=assist", "user=laggy", *s.overrides()])
    assert (cfg.task.risk.mode, cfg.task.risk.horizon, cfg.task.risk.min_safety_range, cfg.task.risk.scale) == \
        ("footprint", 0.25, 0.05, 0.05)


@pytest.mark.slow
def test_risk_calibration_scores_a_short_rollout(tmp_path):
    from wcrl.reproduce.__main__ import main
    from wcrl.reproduce.risk_calibration import GRID

    out = main(["risk_calibration", "--steps", "80", "--num-envs", "2", "--users", "laggy", "--out", str(tmp_path)])
    assert set(out["results"]) == set(GRID)
    for by_user in out["results"].values():
        v = by_user["laggy"]
        assert 0.0 <= v["flagged"] <= 1.0 and v["n_safe"] + v["n_before"] <= 80
        for k in ("hit", "false_alarm"):
            assert math.isnan(v[k]) or 0.0 <= v[k] <= 1.0
    text = (tmp_path / "risk_calibration.md").read_text()
    assert "| laggy | 80 |" in text and "Chosen:" in text and (tmp_path / "risk_calibration.json").is_file()


def test_the_imminent_variant_is_the_committed_calibrations_choice():
    """``+assist_variant=imminent`` trains with the risk that the committed ``risk_calibration`` chose."""
    import json

    from wcrl.config import compose
    from wcrl.reproduce.common import RESULTS

    chosen = json.loads((RESULTS / "ch4" / "risk_calibration" / "risk_calibration.json").read_text())["chosen"]
    cfg = compose("train", ["+experiment=assist", "user=laggy", "+assist_variant=imminent"])
    for o in chosen["overrides"]:
        key, value = o.split("=")
        got = cfg.task.risk[key.rsplit(".", 1)[1]]
        assert (got == value) if key.endswith(".mode") else float(got) == float(value), key
