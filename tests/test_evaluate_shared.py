"""Shared-control evaluation (wcrl.evaluate_shared); the Chapter 4 table builders: tests/test_reproduce.py."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from wcrl.config import compose
from wcrl.evaluate_shared import _fresh, _row, evaluate_user, summarise, load_user_config


def _rows():
    a = _fresh() | {"steps": 10, "psi": 5.0, "clear": 10 * 0.5, "reward": 3.0}
    b = _fresh() | {"steps": 30, "psi": 30.0, "clear": 30 * 0.1, "reward": -1.0}
    return [_row(0, a, 11, 11, False, 100, 0.05), _row(1, b, 3, 11, True, 100, 0.05)]


def test_summary_metrics_by_hand():
    s = summarise(_rows(), "uc_sac", "laggy")
    assert s["success_rate"] == pytest.approx((1.0 + 3 / 11) / 2)
    assert s["crash_rate"] == 0.5
    assert s["step_ratio"] == pytest.approx((0.1 + 0.3) / 2)
    assert s["clearance_m"] == pytest.approx((10 * 0.5 + 30 * 0.1) / 40)  # per step, over all steps
    assert s["agreeability"] == pytest.approx(35 / 40)
    assert s["time_s"] == pytest.approx(0.5)  # only the episode that reached every goal
    assert s["full_success"] == 0.5


def test_unknown_user_is_a_clear_error():
    with pytest.raises(ValueError, match="unknown simulated user 'clumsy'"):
        load_user_config("clumsy")
    assert load_user_config("laggy").p == 0.55


@pytest.mark.slow
def test_unassisted_episodes_end_to_end():
    cfg = compose("evaluate_shared", ["assist=none", "eval.episodes=3", "eval.num_envs=2", "eval.max_steps=40",
                                      "eval.draw_episodes=1"])
    summary, rows = evaluate_user(cfg, "laggy")
    assert len(rows) == 3 and summary["episodes"] == 3
    assert summary["agreeability"] == pytest.approx(1.0)  # the user's command is what is executed
    assert all(r["n_goals"] == 11 for r in rows)  # the combined scenario
    assert all(r["steps"] <= 40 for r in rows) and 0.0 <= summary["success_rate"] <= 1.0
    assert rows[0]["xy"].shape[1] == 2 and len(rows[0]["xy"]) == rows[0]["steps"]
    assert math.isfinite(summary["clearance_m"]) and summary["clearance_m"] > 0
    again, _ = evaluate_user(cfg, "laggy")
    assert json.dumps(again) == json.dumps(summary)  # same seed, same episodes (NaN-safe comparison)
    assert np.isfinite(summary["reward"])


@pytest.mark.slow
@pytest.mark.parametrize("assist", ["dlaff_sonar", "dlaff_lidar"])
def test_dlaff_assistance_damps_the_users_command(assist):
    cfg = compose("evaluate_shared", [f"assist={assist}", "eval.episodes=2", "eval.num_envs=2", "eval.max_steps=40"])
    summary, rows = evaluate_user(cfg, "twitchy")
    assert summary["assist"] == assist and len(rows) == 2
    assert 0.0 < summary["agreeability"] <= 1.0
