"""Issue 20, configs and the command line: every bad value or override ends with one line naming the key
and what is allowed, and exit status 2 (HYDRA_FULL_ERROR=1 still gives the traceback); multiruns
work with any number of overrides."""
from __future__ import annotations

import importlib
import os
import subprocess
import sys
from pathlib import Path

import pytest

from wcrl.cli import EXIT_USAGE, run

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT / "policies" / "uc_sac_laggy_footprint" / "policy.pt"
AUTONOMOUS = ROOT / "policies" / "sac_wst" / "policy.pt"


def _cli(module: str, args: list[str], tmp_path, capsys, monkeypatch) -> str:
    """Run ``python -m <module> <args>`` in this process; return its one stderr line (exit status 2 asserted)."""
    monkeypatch.delenv("HYDRA_FULL_ERROR", raising=False)
    monkeypatch.setattr(sys, "argv", [module, *args, f"hydra.run.dir={tmp_path / 'run'}"])
    capsys.readouterr()
    with pytest.raises(SystemExit) as info:
        run(importlib.import_module(module).main)
    assert info.value.code == EXIT_USAGE
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: "), err
    return err[0]


CASES = [
    # (module, overrides, pieces of the one line)
    ("wcrl.train", ["train.batch_size=0"], ["train.batch_size", "positive integer", "got 0"]),
    ("wcrl.train", ["train.batch_size=-3"], ["train.batch_size", "got -3"]),
    ("wcrl.train", ["train.eval_every=0"], ["train.eval_every", "positive integer"]),
    ("wcrl.train", ["train.checkpoint_every=0"], ["train.checkpoint_every", "positive integer"]),
    ("wcrl.train", ["train.utd_ratio=nan"], ["train.utd_ratio", "finite number", "nan"]),
    ("wcrl.train", ["train.total_steps=-5"], ["train.total_steps", "got -5"]),
    ("wcrl.train", ["train.batch_size=abc"], ["train.batch_size", "'abc'"]),
    ("wcrl.train", ["train.buffer_size=10"], ["train.buffer_size", "train.batch_size=256"]),
    ("wcrl.train", ["train.foo=1"], ["train.foo", "not a known key", "+train.foo"]),
    ("wcrl.train", ["+train.foo=1"], ["train.foo", "not a known setting"]),
    ("wcrl.train", ["algo=nope"], ["algo", "unknown option 'nope'", "sac"]),
    ("wcrl.train", ["seed=[1"], ["seed=[1", "not a valid override"]),
    ("wcrl.train", ["seed=-1"], ["seed", "integer >= 0"]),
    ("wcrl.train", ["algo.builder=this.s"], ["algo.builder", "'this.s' is not a known builder"]),
    ("wcrl.train", ["algo.gamma=2"], ["algo.gamma", "(0, 1]"]),
    ("wcrl.train", ["+algo.env_transforms=[{_target_:builtins.open,file:x}]"], ["algo.env_transforms[0]._target_", "not allowed"]),
    ("wcrl.train", ["train.resume=/"], ["is a directory, not a checkpoint file"]),
    ("wcrl.evaluate", [], ["checkpoint", "a value is required"]),
    ("wcrl.evaluate", [f"checkpoint={AUTONOMOUS}", "eval.episodes=-1"], ["eval.episodes", "positive integer", "got -1"]),
    ("wcrl.evaluate", [f"checkpoint={SHARED}", "eval.episodes=1"], ["shared-control model", "wcrl.evaluate_shared"]),
    ("wcrl.evaluate", [f"checkpoint={ROOT / 'policies'}"], ["is a directory, not a checkpoint file"]),
    ("wcrl.evaluate", ["checkpoint=/no/such.pt"], ["does not exist"]),
    ("wcrl.evaluate_shared", ["users=[clumsy]"], ["users", "optimal", "twitchy"]),
    ("wcrl.evaluate_shared", ["eval.num_envs=0"], ["eval.num_envs", "positive integer"]),
    ("wcrl.showcase", ["episodes=0"], ["episodes", "positive integer", "got 0"]),
    ("wcrl.showcase", ["user=clumsy"], ["user", "unknown option 'clumsy'"]),
    ("wcrl.drive", ["drive.policy=fly"], ["drive.policy", "scripted"]),
    ("wcrl.drive", ["world=nowhere"], ["world", "unknown option 'nowhere'"]),
    ("wcrl.baselines.run_planner", ["planner.episodes=0"], ["planner.episodes", "positive integer"]),
    ("wcrl.deploy.node", ["deploy.controller.stale_after_s=.nan"], ["controller.stale_after_s", "finite number"]),
    ("wcrl.deploy.node", ["deploy.controller.max_reverse_speed=-0.1"], ["controller.max_reverse_speed", "got -0.1"]),
]


#: the cases of the quick subset (a training value, a deploy node key); the rest are ``slow`` (each case is
#: a Hydra app start, ~0.5 s)
FAST = {("wcrl.train", ("train.batch_size=0",)), ("wcrl.deploy.node", ("deploy.controller.stale_after_s=.nan",))}


@pytest.mark.parametrize("module, args, pieces",
                         [c if (c[0], tuple(c[1])) in FAST else pytest.param(*c, marks=pytest.mark.slow) for c in CASES],
                         ids=[f"{c[0].split('.')[-1]}:{' '.join(c[1]) or 'none'}" for c in CASES])
def test_bad_value_or_override_is_one_line_and_exit_2(module, args, pieces, tmp_path, capsys, monkeypatch):
    line = _cli(module, args, tmp_path, capsys, monkeypatch)
    for p in pieces:
        assert p in line, f"{p!r} not in {line!r}"


@pytest.mark.slow
def test_resume_with_other_network_sizes_is_one_line(tiny_checkpoint, tmp_path, capsys, monkeypatch, tiny_overrides):
    line = _cli("wcrl.train", [*tiny_overrides, "algo.model.hidden=[16,16]", f"train.resume={tiny_checkpoint}"],
                tmp_path, capsys, monkeypatch)
    assert "does not fit this run's networks" in line and "shape" in line and str(tiny_checkpoint) in line


@pytest.mark.slow
def test_hydra_full_error_keeps_the_traceback(tmp_path, monkeypatch):
    from wcrl.validation import ConfigError
    import wcrl.train

    monkeypatch.setenv("HYDRA_FULL_ERROR", "1")
    monkeypatch.setattr(sys, "argv", ["wcrl.train", "train.batch_size=0", f"hydra.run.dir={tmp_path}"])
    with pytest.raises(ConfigError, match="train.batch_size"):
        run(wcrl.train.main)
    assert os.environ["HYDRA_FULL_ERROR"] == "1"


@pytest.mark.slow
def test_a_subprocess_prints_one_line(tmp_path):
    """The real command line: stderr is the one line, the exit status 2."""
    res = subprocess.run([sys.executable, "-m", "wcrl.train", "train.eval_every=0", f"hydra.run.dir={tmp_path}"],
                         capture_output=True, text=True, cwd=tmp_path, timeout=120,
                         env={k: v for k, v in os.environ.items() if k != "HYDRA_FULL_ERROR"})
    assert res.returncode == 2, res.stderr[-2000:]
    lines = [ln for ln in res.stderr.splitlines() if ln.strip() and not ln.startswith("pybullet build time")]
    assert lines == ["error: train.eval_every: must be a positive integer, got 0"], res.stderr


@pytest.mark.slow
def test_multirun_with_the_full_tiny_budget_list(tmp_path, tiny_overrides):
    """``-m seed=0,1 +experiment=assist user=laggy`` and every tiny-budget override: the job folders are
    named by job number and seed (Hydra's override_dirname of this list is > 255 characters: ENAMETOOLONG),
    and each job keeps its full override list in .hydra/overrides.yaml."""
    import yaml

    overrides = ["+experiment=assist", "user=laggy", *tiny_overrides]
    assert len(",".join(overrides)) > 255
    res = subprocess.run([sys.executable, "-m", "wcrl.train", "-m", "seed=0,1", *overrides, f"hydra.sweep.dir={tmp_path / 'sweep'}"],
                         capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-3000:]
    jobs = sorted(p.name for p in (tmp_path / "sweep").iterdir() if p.is_dir() and not p.name.startswith("."))
    assert jobs == ["0_seed0", "1_seed1"], jobs
    for job, seed in (("0_seed0", 0), ("1_seed1", 1)):
        d = tmp_path / "sweep" / job
        assert (d / "checkpoints" / "last.pt").is_file()
        saved = yaml.safe_load((d / ".hydra" / "overrides.yaml").read_text())
        low = [o.lower() for o in saved]  # the sweeper writes booleans as True / False
        assert f"seed={seed}" in saved and [o for o in overrides if o.lower() not in low] == [], saved
