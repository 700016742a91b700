"""scripts/package_run.py: a training run folder copied into git with its provenance, and nothing lost on bad input."""
from __future__ import annotations

import importlib.util
import json
import os
from pathlib import Path

import pytest
import torch

from wcrl.checkpoint import save_checkpoint
from wcrl.reproduce.runs import discover, is_run_dir

ROOT = Path(__file__).resolve().parents[1]


def _script():
    path = ROOT / "scripts" / "package_run.py"
    spec = importlib.util.spec_from_file_location(path.stem, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _run(tmp_path: Path) -> Path:
    run = tmp_path / "outputs" / "fp_s2"
    (run / ".hydra").mkdir(parents=True)
    (run / "checkpoints").mkdir()
    (run / ".hydra" / "config.yaml").write_text("seed: 2\nalgo:\n  name: uc_sac\n")
    (run / ".hydra" / "overrides.yaml").write_text("- +experiment=assist\n- user=laggy\n- seed=2\n")
    (run / ".hydra" / "hydra.yaml").write_text("hydra:\n  runtime:\n    cwd: /somewhere/on/this/machine\n")
    save_checkpoint({"step": 325056, "updates": 80000, "algo": "uc_sac", "best_metric": ["return"],
                     "best_score": [12.5]}, run / "checkpoints" / "best.pt")
    save_checkpoint({"step": 500032, "updates": 123760, "algo": "uc_sac"}, run / "checkpoints" / "last.pt")
    torch.save({"storage": torch.zeros(3)}, run / "checkpoints" / "buffer_500032.pt")
    (run / "history.json").write_text(json.dumps({"train": [[1024, -3.0]],
                                                  "eval": [[25024, -93.5, 0.0, 1.0], [50048, -74.25, 0.125, 0.5]]}))
    t0 = (run / ".hydra" / "config.yaml").stat().st_mtime
    os.utime(run / "checkpoints" / "last.pt", (t0 + 2530, t0 + 2530))
    return run


def test_package_copies_config_and_checkpoints_and_writes_provenance(tmp_path):
    run = _run(tmp_path)
    dest = tmp_path / "policies" / "ch4" / "fp_s2"
    prov = _script().package(run, dest, ["best.pt", "last.pt"], commit="abc1234", note="beside one training")
    assert sorted(p.name for p in (dest / ".hydra").iterdir()) == ["config.yaml", "overrides.yaml"]  # no hydra.yaml
    assert sorted(p.name for p in (dest / "checkpoints").iterdir()) == ["best.pt", "last.pt", "provenance.json"]
    on_disk = json.loads((dest / "checkpoints" / "provenance.json").read_text())
    assert on_disk == json.loads(json.dumps(prov))
    assert prov["name"] == "ch4/fp_s2" and prov["seed"] == 2 and prov["algo"] == "uc_sac"
    assert prov["checkpoints"]["best.pt"]["env_steps"] == 325056
    assert prov["checkpoints"]["last.pt"]["updates"] == 123760
    assert prov["command"].startswith("python -m wcrl.train +experiment=assist user=laggy seed=2 hydra.run.dir=")
    assert prov["wall_clock_s"] == 2530 and "beside one training" in prov["wall_clock_note"]
    assert prov["learning_curve"]["points"] == [[25024, -93.5, 0.0, 1.0], [50048, -74.25, 0.125, 0.5]]
    assert is_run_dir(dest) and [r.checkpoint.name for r in discover(dest.parent)] == ["best.pt"]
    assert not dest.with_name("fp_s2.staging").exists()


def test_a_missing_checkpoint_names_it_and_leaves_the_packaged_folder_as_it_was(tmp_path):
    mod = _script()
    run = _run(tmp_path)
    dest = tmp_path / "policies" / "ch4" / "fp_s2"
    mod.package(run, dest, ["best.pt"], commit="abc1234")
    before = (dest / "checkpoints" / "best.pt").read_bytes()
    with pytest.raises(FileNotFoundError, match="step_999.pt"):
        mod.package(run, dest, ["step_999.pt"], commit="abc1234")
    assert (dest / "checkpoints" / "best.pt").read_bytes() == before


def test_a_file_that_is_not_a_training_checkpoint_is_refused_by_name(tmp_path):
    mod = _script()
    run = _run(tmp_path)
    torch.save({"weights": torch.zeros(2)}, run / "checkpoints" / "best.pt")
    with pytest.raises(ValueError, match="best.pt: not a wcrl.train checkpoint"):
        mod.package(run, tmp_path / "policies" / "x", ["best.pt"], commit="abc1234")
    assert not (tmp_path / "policies" / "x").exists()
