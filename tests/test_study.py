"""The study report (issue 21): paired statistics, recorded runs -> the Sec. 4.6.3 / 5.5 tables, and a
simulated cohort of 13 participants through the whole pipeline (trial order, recorded runs, report)."""
from __future__ import annotations

import importlib.util
import json
import math

import numpy as np
import pytest

# scipy is found, not imported, at collection (wcrl.study imports scipy.stats where it tests): the quick subset
# (pytest -m "not slow") runs none of its statistics
pytestmark = pytest.mark.skipif(importlib.util.find_spec("scipy") is None, reason="could not import 'scipy.stats'")

from wcrl.deploy.trial import RunRecorder, assistance_order  # noqa: E402
from wcrl.study import cohens_dz, load_study, main, paired_stats, rank_biserial, study_report  # noqa: E402


@pytest.mark.slow
def test_effect_sizes_and_wilcoxon_match_their_definitions():
    from scipy import stats as scipy_stats

    d = np.array([1.0, 2.0, 3.0, -4.0, 0.0])
    # ranks of |d| over the non-zero differences: 1, 2, 3, 4 -> R+ = 6, R- = 4
    assert rank_biserial(d) == pytest.approx((6 - 4) / 10)
    assert rank_biserial([2.0, 1.0, 0.5]) == 1.0 and rank_biserial([-1.0, -3.0]) == -1.0
    assert math.isnan(rank_biserial([0.0, 0.0]))
    nz = d[d != 0]
    assert cohens_dz(nz) == pytest.approx(nz.mean() / nz.std(ddof=1))
    assert math.isnan(cohens_dz([1.0])) and math.isnan(cohens_dz([2.0, 2.0]))
    off = np.array([5.0, 3.0, 8.0, 6.0, 4.0, 7.0, 2.0, 9.0])
    on = off - np.array([2.0, 1.0, 3.5, 0.0, 1.5, 4.0, -0.5, 2.5])
    s = paired_stats(off, on)
    ref = scipy_stats.wilcoxon(on - off, zero_method="wilcox")
    assert s["n"] == 8 and s["wilcoxon_w"] == pytest.approx(ref.statistic) and s["p_value"] == pytest.approx(ref.pvalue)
    assert s["diff_mean"] == pytest.approx((on - off).mean()) and s["rank_biserial"] < 0 and s["cohens_dz"] < 0
    assert "1 zero difference dropped" in s["note"]
    assert s["change_pct"] == pytest.approx(100 * np.mean((on - off) / off))
    same = paired_stats([1.0, 2.0], [1.0, 2.0])
    assert same["p_value"] == 1.0 and same["note"] == "all differences zero"
    gap = paired_stats([1.0, math.nan, 3.0], [2.0, 5.0, math.nan])  # pairs with a NaN are left out
    assert gap["n"] == 1


def _real_run(out, p, k, assist, collisions, dur, rng_range, user=(0.5, 0.0), cmd_frac=1.0):
    rec = RunRecorder(p, k, assist, course="real_circuit", v_max=0.67, w_max=1.3)
    for i in range(int(dur / 0.05) + 1):
        t = i * 0.05
        rec.bumper(i in collisions, t)
        rec.record(t, (i * 0.01, 0.0, 0.0), (0.3, 0.0), user, (user[0] * 0.67 * cmd_frac, 0.0), "ok", rng_range)
    rec.finish(out)


@pytest.mark.slow
def test_report_from_recorded_real_chair_runs(tmp_path):
    """Runs as the ROS node records them (RunRecorder): the joystick table, pairs, thesis columns."""
    for p in (1, 2, 3, 4):
        for k, on in enumerate(assistance_order(p)):
            _real_run(tmp_path, p, k, on, collisions=() if on else (3, 4, 40)[: p % 3 + 1], dur=50 + 10 * on + p,
                      rng_range=0.42 if on else 0.38, cmd_frac=0.8 if on else 1.0)
    runs = load_study(tmp_path / "runs")  # the runs folder itself works too
    assert len(runs) == 8 and {r["interface"] for r in runs} == {"joystick"}
    rep = study_report(runs)
    assert rep["kind"] == "joystick" and rep["participants"] == 4 and rep["completed"] == {"off": 1.0, "on": 1.0}
    m = rep["metrics"]
    assert m["time_s"]["diff_mean"] == pytest.approx(10.0) and m["time_s"]["rank_biserial"] == 1.0
    assert m["clearance_cm"]["on_mean"] == pytest.approx(42.0) and m["clearance_cm"]["off_mean"] == pytest.approx(38.0)
    assert m["collisions"]["on_mean"] == 0 and m["collisions"]["diff_mean"] < 0
    assert m["agreeability"]["off_mean"] == pytest.approx(1.0) and m["agreeability"]["on_mean"] < 1.0
    assert [p["order"] for p in rep["pairs"]] == ["AB", "BA", "AB", "BA"]
    assert main(["--runs", str(tmp_path), "--out", str(tmp_path / "report")]) == 0
    md = (tmp_path / "report" / "study.md").read_text()
    assert "Sec. 4.6.3 (joystick)" in md and "52.1 (4.7)" in md and "rank-biserial" in md
    assert (tmp_path / "report" / "study.png").stat().st_size > 5000
    data = json.loads((tmp_path / "report" / "study.json").read_text())
    assert data["participants"] == 4 and data["metrics"]["time_s"]["n"] == 4
    # a participant with one condition only is left out and named
    _real_run(tmp_path, 5, 0, True, (), 55, 0.4)
    assert study_report(load_study(tmp_path))["missing"] == [5]


def test_report_errors(tmp_path, capsys):
    assert main(["--runs", str(tmp_path)]) == 2
    assert "no runs/ folder" in capsys.readouterr().err
    _real_run(tmp_path, 1, 0, True, (), 5, 0.4)
    assert main(["--runs", str(tmp_path)]) == 2
    assert "both conditions" in capsys.readouterr().err


@pytest.mark.slow
def test_simulated_cohort_end_to_end(tmp_path):
    """13 simulated head-control participants, counterbalanced, recorded, reported (short runs)."""
    out = tmp_path / "cohort"
    assert main(["--simulate", "--study", "head", "--participants", "13", "--max-time-s", "1.5", "--runs-dir", str(out),
                 "--world", "wst_train", "--scenario", "sc1", "--assist", "uc_sac_laggy_footprint"]) == 0
    recs = sorted(out.glob("runs/p*_run*.json"))
    assert len(recs) == 26 and len(list(out.glob("runs/*.csv"))) == 26
    for p in range(1, 14):
        for k, on in enumerate(assistance_order(p)):
            rec = json.loads((out / "runs" / f"p{p:03d}_run{k}.json").read_text())
            row = rec["row"]
            assert row["assistance"] == on and row["participant"] == p and row["run"] == k
            assert rec["extra"]["participant_kind"] == "simulated" and rec["extra"]["user"] == "head_control"
            assert row["steps"] == 30 and rec["site"] == "sim:wst_train"
            if not on:
                assert row["agreeability"] == pytest.approx(1.0)  # the user's command was executed
    # the same participant starts both runs from the same pose (common random numbers)
    a, b = (json.loads((out / "runs" / f"p004_run{k}.json").read_text())["steps"][0] for k in (0, 1))
    assert abs(a["x"] - b["x"]) < 0.05 and abs(a["y"] - b["y"]) < 0.05
    md = (out / "study.md").read_text()
    assert "Sec. 5.5 (head control)" in md and "N = 13 simulated `head_control` users" in md and "at most 1.5 s" in md
    assert "13 participants with both conditions (26 runs" in md and "159.4 (51.2)" in md
    rep = json.loads((out / "study.json").read_text())
    assert rep["participants"] == 13 and rep["metrics"]["agreeability"]["on_mean"] < 1.0
    assert [p["order"] for p in rep["pairs"]][:2] == ["AB", "BA"]
    # the trial tables of wcrl.evaluate's format are there too
    assert (out / "eval_summary.md").exists() and (out / "eval_episodes.csv").exists()
    # a second report of the same folder elsewhere keeps the cohort's description
    assert main(["--runs", str(out), "--out", str(tmp_path / "again")]) == 0
    assert "--participants 13" in (tmp_path / "again" / "study.md").read_text()


def test_reproduce_study_is_wcrl_study(tmp_path, capsys):
    """python -m wcrl.reproduce study passes its options on to wcrl.study."""
    from wcrl.reproduce.__main__ import main

    assert main(["study", "--runs", str(tmp_path / "none")]) == 2
    assert "none" in capsys.readouterr().err
