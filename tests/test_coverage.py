"""python -m wcrl.reproduce coverage: saturated range sensors at training starts (issue 16)."""
from __future__ import annotations

import argparse

import pytest

from wcrl.reproduce.coverage import run_coverage


def test_coverage_counts_saturated_sonars_per_world(tmp_path):
    args = argparse.Namespace(worlds=["empty_hall", "wst_train"], resets=2, seed=0, set=[], out=str(tmp_path))
    counts = run_coverage(args)
    assert counts["empty_hall"].tolist() == [11] * 8  # nothing within 3 m anywhere near the hall's centre
    assert counts["wst_train"].max() < 6  # the track's corridors: walls in range of most sonars
    text = (tmp_path / "coverage.md").read_text()
    assert "| empty_hall | 8 | 100.0% | 100.0% | 100.0% | 11.00 of 11 |" in text
    assert "--worlds empty_hall wst_train --resets 2 --seed 0" in text


def test_coverage_refuses_no_resets(tmp_path):
    with pytest.raises(SystemExit, match="--resets"):
        run_coverage(argparse.Namespace(worlds=["wst_train"], resets=0, seed=0, set=[], out=str(tmp_path)))
