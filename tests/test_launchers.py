"""Hydra multiruns: the basic and joblib launchers run sweeps; the Slurm launcher composes."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from hydra import compose, initialize_config_module
from hydra.core.global_hydra import GlobalHydra

from wcrl.config import register_resolvers

ROOT = Path(__file__).resolve().parents[1]


def _compose_hydra(overrides):
    register_resolvers()
    GlobalHydra.instance().clear()
    with initialize_config_module(config_module="wcrl.conf", version_base="1.3"):
        return compose("train", overrides=overrides, return_hydra_config=True)


@pytest.mark.slow
def test_slurm_launcher_composes():
    cfg = _compose_hydra(["hydra/launcher=slurm", "hydra.launcher.partition=gpu"])
    assert "submitit" in cfg.hydra.launcher._target_.lower()
    assert cfg.hydra.launcher.cpus_per_task == 4 and cfg.hydra.launcher.partition == "gpu"


def test_local_parallel_launcher_composes():
    cfg = _compose_hydra(["hydra/launcher=local_parallel"])
    assert "joblib" in cfg.hydra.launcher._target_.lower() and cfg.hydra.launcher.n_jobs == 2


def _multirun(tmp_path: Path, launcher: str) -> list[dict]:
    cmd = [sys.executable, "-m", "wcrl.drive", "-m", "seed=0,1", "world=arena", "drive.policy=random", "world.max_steps=40",
           f"hydra/launcher={launcher}", f"hydra.sweep.dir={tmp_path}", "hydra.sweep.subdir=${seed}"]
    res = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=300, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert res.returncode == 0, res.stderr[-3000:]
    return [json.loads((tmp_path / str(s) / "metrics.json").read_text())[0] for s in (0, 1)]


@pytest.mark.slow
def test_multirun_basic_launcher(tmp_path):
    rows = _multirun(tmp_path, "basic")
    assert all(r["steps"] <= 40 for r in rows)
    assert rows[0] != rows[1]  # different seeds, different random drives


@pytest.mark.slow
def test_multirun_joblib_launcher(tmp_path):
    rows = _multirun(tmp_path, "local_parallel")
    assert len(rows) == 2 and rows[0] != rows[1]
