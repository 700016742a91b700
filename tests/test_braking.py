"""Where an assistive model stops its user (``python -m wcrl.reproduce braking``, :mod:`wcrl.reproduce.braking`;
issue 17, docs/results/chapter4.md "Why the twitchy model brakes")."""
from __future__ import annotations

import math

import numpy as np
import pytest


def test_bins_count_the_forward_commands_the_agent_stops():
    from wcrl.reproduce.braking import RANGE_BANDS, bins
    from wcrl.reproduce.risk_scale import SUBSETS

    width = np.array([1.0, 1.0, 1.4, 3.0, 6.6])
    min_range = np.array([0.18, 0.2, 0.35, 0.9, 3.0])
    user_v = np.array([0.8, 0.5, 0.05, 0.9, 0.6])
    agent_v = np.array([-0.5, 0.4, -1.0, 0.9, 0.0])
    b = bins(width, min_range, user_v, agent_v)
    assert set(b) == {label for label, _ in SUBSETS} | {label for label, _, _ in RANGE_BANDS}
    assert b["all"]["steps"] == 5 and b["all"]["forward"] == 4 and b["all"]["brake"] == pytest.approx(0.25)
    narrow = b["passage < 1.2 m"]
    assert narrow["steps"] == 2 and narrow["share"] == pytest.approx(0.4) and narrow["brake"] == pytest.approx(0.5)
    assert narrow["agent_v"] == pytest.approx(-0.05) and narrow["user_v"] == pytest.approx(0.65)
    mid = b["min sonar 0.3-0.5 m"]  # its one step is no forward command: no brake share
    assert mid["steps"] == 1 and mid["forward"] == 0 and math.isnan(mid["brake"])
    assert b["min sonar >= 0.5 m"]["brake"] == 0.0  # agent v 0 is no reverse


def test_run_name_is_the_run_folder():
    from wcrl.reproduce.braking import run_name

    assert run_name("policies/ch4_u4650k/uc_sac_twitchy_imminent_s0/checkpoints/best.pt") == "uc_sac_twitchy_imminent_s0"
    assert run_name("policies/uc_sac_laggy_imminent/policy.pt") == "policy"


def test_unknown_world_is_refused(tmp_path):
    from wcrl.reproduce.__main__ import main

    with pytest.raises(SystemExit, match="--worlds"):
        main(["braking", "--checkpoint", "policies/uc_sac_laggy_imminent/policy.pt", "--worlds", "arena", "--out", str(tmp_path)])


@pytest.mark.slow
def test_braking_measures_a_short_rollout_in_both_worlds(tmp_path):
    from wcrl.reproduce.__main__ import main

    results = main(["braking", "--checkpoint", "policies/uc_sac_laggy_imminent/policy.pt", "--user", "twitchy", "--steps", "16",
                    "--num-envs", "2", "--out", str(tmp_path)])
    assert set(results) == {"training", "track"}
    for m in results.values():
        assert m["user"] == "twitchy" and m["steps"] == 16
        assert m["bins"]["all"]["share"] == 1.0 and 0 <= m["bins"]["all"]["forward"] <= 16
    text = (tmp_path / "policy.md").read_text()
    assert "| track | all | 16 (100.0%)" in text and "--user twitchy" in text
