"""python -m wcrl.reproduce curves: reading the in-training evaluation logs of several runs."""
from __future__ import annotations

import argparse

import numpy as np
import pytest

from wcrl.reproduce.curves import read_curves, run_curves


def _run(tmp_path, name, rows):
    run = tmp_path / name
    ev = run / "logs" / "sac_seed0" / "scalars" / "eval"
    (ev / "procedural").mkdir(parents=True)
    (ev / "goals_sc2.csv").write_text("".join(f"{s},{v}\n" for s, v in rows))
    (ev / "procedural" / "success.csv").write_text("25000,0.5\n")
    return run


def test_curves_reads_logs_of_several_runs(tmp_path):
    a = _run(tmp_path, "a", [(25000, 0.0), (50000, 0.4), (75000, 0.2)])
    b = _run(tmp_path, "b", [(25000, 0.6)])
    assert sorted(read_curves(a)) == ["goals_sc2", "procedural/success"]
    assert read_curves(a, ["goals_sc2"])["goals_sc2"].tolist() == [[25000, 0.0], [50000, 0.4], [75000, 0.2]]
    out = tmp_path / "out"
    args = argparse.Namespace(runs=[str(a), str(b)], keys=["goals_sc2", "missing"], out=str(out), name="cmp")
    curves = run_curves(args)
    assert np.allclose(curves["b"]["goals_sc2"], [[25000, 0.6]])
    text = (out / "cmp.md").read_text()
    assert "| a | goals_sc2 | 3 | 25000-75000 | 0.200 | 0.400 (50000) | 0.200 |" in text
    assert (out / "cmp.png").stat().st_size > 1000


def test_curves_refuses_a_run_without_logs_and_a_malformed_row(tmp_path):
    with pytest.raises(FileNotFoundError, match="no in-training evaluation logs"):
        read_curves(tmp_path)
    a = _run(tmp_path, "a", [(25000, 0.0)])
    (a / "logs" / "sac_seed0" / "scalars" / "eval" / "goals_sc2.csv").write_text("25000,0.0\n50000,oops\n")
    with pytest.raises(ValueError, match="line 2"):
        read_curves(a, ["goals_sc2"])
