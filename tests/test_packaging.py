"""The plain wheel carries the configs and world files, and Hydra finds ``pkg://wcrl.conf`` in it."""
from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

CHECK = r"""
import sys, wcrl, wcrl.conf, wcrl.envs
from pathlib import Path
target = Path(sys.argv[1]).resolve()
for mod in (wcrl, wcrl.conf, wcrl.envs):
    assert target in Path(mod.__file__).resolve().parents, (mod.__name__, mod.__file__)
from wcrl.config import compose
cfg = compose("config", ["world=wst_unseen", "sensors=lidar"])
assert cfg.world.name == "wst_unseen" and "lidar" in cfg.sensors.range_sensors
from wcrl.sim.world import available_worlds, load_world
assert {"wst_train", "wst_unseen", "arena", "real_circuit"} <= set(available_worlds())
load_world("wst_train")
print("ok")
"""


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run([sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps", "--no-build-isolation", "-q", "-w", str(out)],
                   check=True, capture_output=True)
    return next(out.glob("wcrl-*.whl"))


@pytest.mark.slow
def test_wheel_contains_configs_and_worlds(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    for f in ["wcrl/conf/config.yaml", "wcrl/conf/sensors/sonar.yaml", "wcrl/conf/world/wst_train.yaml",
              "wcrl/worlds/wst_train.yaml", "wcrl/worlds/arena.yaml", "wcrl/envs/wheelchair_env.py", "wcrl/losses/__init__.py"]:
        assert f in names, f


@pytest.mark.slow
def test_hydra_finds_configs_in_plain_wheel(wheel, tmp_path):
    target = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(target)  # a pure-Python wheel installs by extraction
    res = subprocess.run([sys.executable, "-c", CHECK, str(target)], cwd=tmp_path, env={"PYTHONPATH": str(target), "PATH": "/usr/bin:/bin"},
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.strip().endswith("ok")
