"""A smoke run of each script with a tiny budget (as TorchRL runs its sota scripts): the entry points
that have no test of their own elsewhere."""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _script(rel: str):
    path = ROOT / "scripts" / rel
    spec = importlib.util.spec_from_file_location(path.stem, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow
def test_render_worlds_draws_a_world_and_a_generated_building(tmp_path):
    mod = _script("render_worlds.py")
    assert mod.main(["--worlds", "empty_hall", "--procedural", "1", "--out", str(tmp_path), "--dpi", "30"]) == 0
    assert (tmp_path / "empty_hall.png").stat().st_size > 1000
    assert (tmp_path / "procedural_0.png").stat().st_size > 1000


def test_bench_env_runs(capsys):
    out = _script("bench/bench_env.py").main(["--steps", "40", "--repeats", "1", "--num-envs", "2"])
    assert out and "chair" in capsys.readouterr().out.lower()


@pytest.mark.slow
def test_bench_planners_runs(monkeypatch, tmp_path):
    mod = _script("bench/bench_planners.py")
    out = tmp_path / "planners.md"
    monkeypatch.setattr(sys, "argv", ["bench_planners.py", "--steps", "3", "--samples", "5", "--out", str(out)])
    mod.main()
    assert "DWA" in out.read_text()
