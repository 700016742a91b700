"""Knobs in their places (issue 18): ``conf/`` is the single source of every configurable default.

The rule: a value a user can configure lives in a YAML file of ``conf/``; the dataclass (or
constructor) that reads it mirrors that file, field for field, with the same defaults, so code that
builds one without the YAML (a test, a notebook) gets exactly what the CLI gets. These tests hold
every config dataclass and every configurable constructor to it: same names (every field has a YAML
home, every YAML key is a field) and equal defaults.
"""
from __future__ import annotations

import inspect
from dataclasses import MISSING, fields
from pathlib import Path

import pytest
import yaml

CONF = Path(__file__).resolve().parents[1] / "conf"


def _yaml(rel: str) -> dict:
    return yaml.safe_load((CONF / rel).read_text())


def _defaults(cls) -> dict:
    out = {}
    for f in fields(cls):
        if f.default is not MISSING:
            out[f.name] = f.default
        elif f.default_factory is not MISSING:
            out[f.name] = f.default_factory()
    return out


def _same(a, b) -> bool:
    norm = (lambda v: list(v) if isinstance(v, tuple) else v)
    return norm(a) == norm(b)


def _mirror(defaults: dict, conf: dict, where: str, code_only=()) -> None:
    unknown = sorted(set(conf) - set(defaults))
    assert not unknown, f"{where}: YAML key(s) {unknown} are not fields"
    homeless = sorted(set(defaults) - set(conf) - set(code_only))
    assert not homeless, f"{where}: field(s) {homeless} have no YAML home"
    diff = {k: (defaults[k], conf[k]) for k in conf if not _same(defaults[k], conf[k])}
    assert not diff, f"{where}: code default != YAML value: {diff}"


def _task_yaml() -> tuple[dict, dict]:
    auto, shared = _yaml("task/autonomous.yaml"), _yaml("task/shared_control.yaml")
    return auto, shared


def test_task_options_are_the_task_groups_top_level_keys():
    from wcrl.config import TASK_SUBNODES
    from wcrl.tasks.navigation import TaskConfig

    auto, _ = _task_yaml()
    assert "task" not in auto  # task.crash_range, not task.task.crash_range
    _mirror(_defaults(TaskConfig), {k: v for k, v in auto.items() if k not in TASK_SUBNODES}, "conf/task/autonomous.yaml")


def test_reward_config_mirrors_both_task_files():
    """Autonomous keys live in autonomous.yaml, the shared-control ones in shared_control.yaml (which
    inherits the rest); ``mode`` is each file's choice (the dataclass default is the autonomous one)."""
    from wcrl.tasks.rewards import RewardConfig

    auto, shared = _task_yaml()
    d = _defaults(RewardConfig)
    _mirror(d, auto["reward"] | {k: v for k, v in shared["reward"].items() if k != "mode"}, "task.reward")
    assert auto["reward"]["mode"] == d["mode"] == "autonomous" and shared["reward"]["mode"] == "shared_control"
    repeated = sorted(k for k in shared["reward"] if k != "mode" and k in auto["reward"])
    assert not repeated, f"shared_control.yaml repeats autonomous.yaml's reward key(s) {repeated}: one place each"


def test_robot_physics_randomisation_sensors():
    from wcrl.sim.robot import RobotParams
    from wcrl.sim.sensors import RangeSensorConfig
    from wcrl.sim.simulator import PhysicsConfig, RandomizationConfig

    _mirror(_defaults(RobotParams), _yaml("robot/spectra_xtr2.yaml"), "conf/robot/spectra_xtr2.yaml")
    _mirror(_defaults(PhysicsConfig), _yaml("physics/default.yaml"), "conf/physics/default.yaml")
    _mirror(_defaults(RandomizationConfig), _yaml("randomization/none.yaml"), "conf/randomization/none.yaml")
    # one dataclass for both kinds: its defaults are the default suite's sonar; the LiDAR-only fields
    # are the LiDAR file's
    d = _defaults(RangeSensorConfig)
    lidar = _yaml("sensors/lidar.yaml")["range_sensors"]["lidar"]
    lidar_only = ("n_beams", "lidar_mount")
    _mirror(d, _yaml("sensors/sonar.yaml")["range_sensors"]["sonar"], "conf/sensors/sonar.yaml", code_only=lidar_only)
    for k in lidar_only:
        assert _same(d[k], lidar[k]), k
    assert set(lidar) <= set(d)


def test_generator_baselines_controller():
    from wcrl.baselines.dlaff import DLAFFConfig
    from wcrl.baselines.dwa import DWAConfig
    from wcrl.deploy.controller import ControllerConfig
    from wcrl.sim.generator import GeneratorConfig

    _mirror(_defaults(GeneratorConfig), _yaml("world/procedural.yaml")["generator"], "conf/world/procedural.yaml")
    _mirror(_defaults(DWAConfig), _yaml("baseline/dwa.yaml")["dwa"], "conf/baseline/dwa.yaml")
    for name in ("dlaff_sonar", "dlaff_lidar"):
        _mirror(_defaults(DLAFFConfig), _yaml(f"baseline/{name}.yaml")["dlaff"], f"conf/baseline/{name}.yaml")
    _mirror(_defaults(ControllerConfig), _yaml("deploy/real_robot.yaml")["controller"], "conf/deploy/real_robot.yaml")


def test_head_control_interface():
    from wcrl.interfaces.head_control import HeadControlConfig

    d = _defaults(HeadControlConfig)
    for mode in ("discrete", "continuous"):
        conf = _yaml(f"interface/head_{mode}.yaml")
        assert conf["mode"] == mode
        _mirror(d | {"mode": mode}, conf, f"conf/interface/head_{mode}.yaml")
    assert d["mode"] == "discrete"


def _params(cls, plumbing=("in_key", "out_key", "seed")) -> dict:
    return {k: p.default for k, p in inspect.signature(cls.__init__).parameters.items()
            if p.default is not inspect.Parameter.empty and k not in plumbing}


@pytest.mark.parametrize("name", sorted(p.stem for p in (CONF / "user").glob("*.yaml") if p.stem != "none"))
def test_simulated_users_mirror_their_yaml(name):
    from wcrl.envs.users import load_user, user_class

    conf = {k: v for k, v in _yaml(f"user/{name}.yaml").items() if k not in ("name", "target_divergence", "_target_", "seed")}
    cls = user_class(name)
    assert load_user(name)["_target_"] == f"{cls.__module__}.{cls.__qualname__}"
    _mirror(_params(cls), conf, f"conf/user/{name}.yaml")


def test_prior_and_risk_mirror_the_shared_control_task():
    from wcrl.envs.risk import Risk
    from wcrl.envs.users import UserPrior

    _, shared = _task_yaml()
    _mirror(_params(UserPrior, ("in_key", "loc_key", "scale_key")), shared["prior"], "task.prior")
    risk = dict(shared["risk"])
    assert risk.pop("enabled") is True  # a switch of the config (Risk or ZeroRisk), not a Risk argument
    risk["min_safety_range"] = shared["reward"]["min_safety_range"]  # ${task.reward.min_safety_range}
    _mirror(_params(Risk, ("layout", "range_key", "action_key", "out_key", "v_max", "w_max", "robot")), risk, "task.risk")


def test_the_default_users_of_the_shared_evaluation_are_the_thesis_columns():
    from wcrl.config import compose
    from wcrl.reproduce.chapter4 import USERS

    assert list(compose("evaluate_shared").users) == list(USERS)
