"""Bad input gives a clear error naming the problem, never a silent wrong result."""
from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import torch

from wcrl.config import compose
from wcrl.envs import ObservationAssembler, WheelchairEnv, autonomous_observation, make_env
from wcrl.sim.robot import RobotParams
from wcrl.sim.sensors import RangeSensorConfig
from wcrl.sim.world import WorldFileError, available_worlds, load_world, parse_world
from wcrl.tasks.navigation import TaskConfig
from wcrl.tasks.rewards import RewardConfig


def _good():
    return {
        "name": "t", "bounds": [-5.0, -5.0, 10.0, 5.0],
        "walls": [[[-1.0, 2.0], [8.0, 2.0]], [[-1.0, -2.0], [8.0, -2.0]]],
        "doors": [{"from": [4.0, -2.0], "to": [4.0, 2.0], "width": 0.9}],
        "ramps": [{"from": [5.0, 0.0], "to": [7.0, 0.0], "width": 1.4, "z_from": 0.0, "z_to": 0.1, "incline": 0.05}],
        "scenarios": [{"name": "s", "start": {"x": -2.0, "y": 0.0, "yaw_deg": 0}, "subgoals": [[8.0, 0.0]]}],
    }


def _with(path, value):
    """A copy of the good world with ``value`` set at ``path`` (a tuple of keys / indices)."""
    data = copy.deepcopy(_good())
    node = data
    for key in path[:-1]:
        node = node[key]
    if value is _DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return data


_DELETE = object()


def test_the_good_world_parses():
    w = parse_world(_good())
    assert w.name == "t" and len(w.scenarios) == 1 and len(w.ramps) == 1
    assert w.ramps[0].incline == pytest.approx(0.05)


# ---------------------------------------------------------------- malformed worlds (dicts)
BAD_WORLDS = [
    # (id, data, pieces the message must contain)
    ("missing top key", _with(("scenarios",), _DELETE), ["top level", "scenarios"]),
    ("unknown top key", {**_good(), "colour": "red"}, ["top level", "colour"]),
    ("door missing key", _with(("doors", 0, "to"), _DELETE), ["doors[0]", "missing", "to"]),
    ("door unknown key", _with(("doors", 0, "colour"), "red"), ["doors[0]", "unknown", "colour"]),
    ("ramp missing key", _with(("ramps", 0, "width"), _DELETE), ["ramps[0]", "missing", "width"]),
    ("start missing key", _with(("scenarios", 0, "start", "y"), _DELETE), ["scenarios[0].start", "missing", "y"]),
    ("scenario unknown key", _with(("scenarios", 0, "goals"), [[1, 1]]), ["scenarios[0]", "unknown", "goals"]),
    ("wall with one point", _with(("walls", 0), [[0.0, 0.0]]), ["walls[0]", "at least 2"]),
    ("wall point with 3 coords", _with(("walls", 1, 1), [1.0, 2.0, 3.0]), ["walls[1][1]", "[x, y]"]),
    ("NaN wall coordinate", _with(("walls", 0, 1, 0), float("nan")), ["walls[0][1][0]", "nan"]),
    ("inf wall coordinate", _with(("walls", 1, 0, 1), float("inf")), ["walls[1][0][1]", "inf"]),
    ("string coordinate", _with(("walls", 0, 0, 0), "1.0"), ["walls[0][0][0]", "finite number"]),
    ("NaN start", _with(("scenarios", 0, "start", "x"), float("nan")), ["scenarios[0].start.x"]),
    ("NaN door width", _with(("doors", 0, "width"), float("nan")), ["doors[0].width"]),
    ("door wider than its wall", _with(("doors", 0, "width"), 5.0), ["doors[0]", "does not fit", "5.0"]),
    ("door off the end of its wall", _with(("doors", 0, "at"), 3.9), ["doors[0]", "does not fit"]),
    ("ramp incline disagrees", _with(("ramps", 0, "incline"), 0.10), ["ramps[0]", "incline", "0.1", "0.05"]),
    ("ramp zero length", _with(("ramps", 0, "to"), [5.0, 0.0]), ["ramps[0]", "zero length"]),
    ("negative ramp height", _with(("ramps", 0, "z_to"), -0.1), ["ramps[0].z_to", ">= 0"]),
    ("subgoal outside bounds", _with(("scenarios", 0, "subgoals"), [[20.0, 0.0]]), ["scenarios[0].subgoals[0]", "outside"]),
    ("no subgoals", _with(("scenarios", 0, "subgoals"), []), ["scenarios[0].subgoals"]),
    ("no scenarios", _with(("scenarios",), []), ["scenarios", "at least one"]),
    ("walls not a list", _with(("walls",), {"a": 1}), ["walls", "expected a list"]),
    ("empty bounds", _with(("bounds",), [0.0, 0.0, 0.0, 1.0]), ["bounds", "empty"]),
    ("bool max_steps", _with(("max_steps",), True), ["max_steps"]),
    ("tasks count", _with(("scenarios", 0, "tasks"), [1, 2]), ["scenarios[0].tasks"]),
]


@pytest.mark.parametrize("data, pieces", [c[1:] for c in BAD_WORLDS], ids=[c[0] for c in BAD_WORLDS])
def test_malformed_world_dict(data, pieces):
    with pytest.raises(WorldFileError) as info:
        parse_world(data, source="bad.yaml")
    msg = str(info.value)
    assert msg.startswith("bad.yaml: "), msg
    for p in pieces:
        assert p in msg, f"{p!r} not in {msg!r}"


def test_world_file_error_is_a_value_error():
    assert issubclass(WorldFileError, ValueError)


def test_top_level_not_a_mapping():
    with pytest.raises(WorldFileError, match="top level"):
        parse_world([1, 2, 3])


# ---------------------------------------------------------------- malformed worlds (files)
def test_load_world_file_errors_name_file_and_element(tmp_path):
    import yaml

    path = tmp_path / "w.yaml"
    path.write_text(yaml.safe_dump(_with(("walls", 0), [[0.0, 0.0]])))
    with pytest.raises(WorldFileError) as info:
        load_world(path)
    assert str(path) in str(info.value) and "walls[0]" in str(info.value)

    path.write_text(yaml.safe_dump(_good()).replace("z_to: 0.1", "z_to: .nan"))
    with pytest.raises(WorldFileError, match=r"ramps\[0\]\.z_to"):
        load_world(str(path))

    path.write_text(yaml.safe_dump(_good()))
    assert load_world(path).name == "t"  # the same file, well formed, loads


def test_load_world_invalid_yaml(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("name: t\nbounds: [0, 0\nwalls: {\n")
    with pytest.raises(WorldFileError) as info:
        load_world(path)
    assert "broken.yaml" in str(info.value) and "not valid YAML" in str(info.value)


def test_load_world_empty_file(tmp_path):
    path = tmp_path / "empty.yaml"
    path.write_text("")
    with pytest.raises(WorldFileError, match="expected a mapping"):
        load_world(path)


@pytest.mark.parametrize("name", ["does_not_exist.yaml", "sub/dir/x.yml"])
def test_load_world_nonexistent_path(tmp_path, name):
    path = tmp_path / name
    with pytest.raises(WorldFileError) as info:
        load_world(path)
    assert "does not exist" in str(info.value) and name.split("/")[-1] in str(info.value)


def test_unknown_world_name_lists_shipped_worlds():
    shipped = available_worlds()
    assert "wst_train" in shipped
    with pytest.raises(WorldFileError) as info:
        load_world("no_such_world")
    msg = str(info.value)
    assert "no_such_world" in msg
    for name in shipped:
        assert name in msg
    with pytest.raises(WorldFileError, match="no_such_world"):
        WheelchairEnv(world="no_such_world")


# ---------------------------------------------------------------- validation gaps (library bugs)
@pytest.mark.parametrize("label", [{"at": [0.0, 0.0]}, "door", {"at": [0.0, 0.0], "text": "a", "colour": "red"}])
def test_malformed_label(label):
    with pytest.raises(WorldFileError, match=r"labels\[0\]"):
        parse_world({**_good(), "labels": [label]})


def test_reference_path_must_pass_through_every_subgoal():
    data = _with(("scenarios", 0, "subgoals"), [[8.0, 0.0], [8.0, 1.0]])
    data["scenarios"][0]["path"] = [[-2.0, 0.0], [8.0, 0.0]]  # misses the second subgoal
    with pytest.raises(WorldFileError, match=r"scenarios\[0\]\.path"):
        parse_world(data)


@pytest.mark.parametrize("extra", [
    {"platforms": [{"center": [0.0, 0.0], "size": [-1.0, 1.0], "height": 0.2}]},
    {"desks": [{"center": [0.0, 0.0], "size": [1.0, -0.6]}]},
    {"desks": [{"center": [0.0, 0.0], "size": [1.0, 0.6], "height": 0.02}]},
], ids=["platform negative size", "desk negative size", "desk lower than its top"])
def test_negative_sized_elements(extra):
    with pytest.raises(WorldFileError, match=r"(platforms|desks)\[0\]"):
        parse_world({**_good(), **extra})


# ---------------------------------------------------------------- config errors
@pytest.fixture(scope="module")
def world():
    return parse_world(_good())


def test_unknown_sensor_kind(world):
    with pytest.raises(ValueError, match="radar"):
        RangeSensorConfig.from_mapping({"kind": "radar"})
    with pytest.raises(ValueError, match="radar"):
        WheelchairEnv(world=world, range_sensors={"sonar": {"kind": "radar"}})


def test_unknown_sensor_option(world):
    with pytest.raises(ValueError, match="fov"):
        RangeSensorConfig.from_mapping({"kind": "sonar", "fov": 50.0})
    with pytest.raises(ValueError, match="beams"):
        WheelchairEnv(world=world, range_sensors={"lidar": {"kind": "lidar", "beams": 10}})


def test_bad_sensor_values(world):
    with pytest.raises(ValueError, match="max_range"):
        RangeSensorConfig.from_mapping({"max_range": -1.0})
    with pytest.raises(ValueError, match="noise_std"):
        RangeSensorConfig.from_mapping({"noise_std": -0.1})


def test_unknown_robot_parameter(world):
    with pytest.raises(ValueError, match="wheelbase"):
        RobotParams.from_mapping({"wheelbase": 0.5})
    with pytest.raises(ValueError, match="wheelbase"):
        WheelchairEnv(world=world, robot={"wheelbase": 0.5})
    with pytest.raises(ValueError, match="wheel_radius"):
        RobotParams.from_mapping({"wheel_radius": float("nan")})


def test_unknown_task_option(world):
    with pytest.raises(ValueError, match="crash_distance"):
        TaskConfig.from_mapping({"crash_distance": 0.1})
    with pytest.raises(ValueError, match="crash_distance"):
        WheelchairEnv(world=world, task={"crash_distance": 0.1})
    with pytest.raises(ValueError, match="'sometimes'"):
        WheelchairEnv(world=world, task={"reset_mode": "sometimes"})


def test_unknown_reward_option(world):
    with pytest.raises(ValueError, match="goal_bonus"):
        RewardConfig.from_mapping({"goal_bonus": 1.0})
    with pytest.raises(ValueError, match="goal_bonus"):
        WheelchairEnv(world=world, reward={"goal_bonus": 1.0})
    with pytest.raises(ValueError, match="'lazy'"):
        WheelchairEnv(world=world, reward={"mode": "lazy"})


def test_unknown_physics_and_randomization_options(world):
    with pytest.raises(ValueError, match="substeps"):
        WheelchairEnv(world=world, physics={"substeps": 3})
    with pytest.raises(ValueError, match="mass_jitter"):
        WheelchairEnv(world=world, randomization={"mass_jitter": 3})


def test_hydra_unknown_group_choice():
    from hydra.errors import ConfigCompositionException, MissingConfigException

    with pytest.raises(MissingConfigException) as info:
        compose("config", ["sensors=foo"])
    assert "sensors/foo" in str(info.value) and "sonar" in str(info.value)  # lists the options
    assert issubclass(MissingConfigException, ConfigCompositionException)
    with pytest.raises(ConfigCompositionException, match="wheelbase"):
        compose("config", ["robot.wheelbase=1"])  # not in the robot group


def test_hydra_appended_unknown_robot_parameter_fails_in_make_env():
    cfg = compose("config", ["+robot.wheelbase=1"])
    with pytest.raises(ValueError, match="wheelbase"):
        make_env(cfg)


# ---------------------------------------------------------------- actions
@pytest.fixture
def env_pair(world):
    envs = [WheelchairEnv(world=world, task={"reset_mode": "eval"}, seed=5) for _ in range(2)]
    yield envs
    for e in envs:
        e.close()


@pytest.mark.parametrize("bad", [[float("nan"), 0.0], [0.0, float("inf")], [float("-inf"), float("nan")]])
def test_non_finite_action_raises(env_pair, bad):
    env = env_pair[0]
    td = env.reset()
    td["action"] = torch.tensor(bad)
    with pytest.raises(ValueError, match="NaN or inf"):
        env.step(td)


def test_wrong_action_size_raises(env_pair):
    env = env_pair[0]
    td = env.reset()
    td["action"] = torch.zeros(3)
    with pytest.raises((ValueError, RuntimeError)) as info:
        env.step(td)
    assert "action" in str(info.value) or "shape" in str(info.value)


def test_out_of_range_action_is_clipped(env_pair):
    a, b = env_pair
    ta, tb = a.reset(), b.reset()
    assert torch.equal(ta["true_pose"], tb["true_pose"])
    for _ in range(15):
        ta["action"] = torch.tensor([5.0, -5.0])
        tb["action"] = torch.tensor([1.0, -1.0])
        na, nb = a.step(ta)["next"], b.step(tb)["next"]
        for key in ("sonar", "velocity", "goal", "imu", "pose", "true_pose", "reward", "done", "crash"):
            assert torch.equal(na[key], nb[key]), key
        ta, tb = na, nb
    assert nb["velocity"][1].item() < -1.0  # it really turned right at full rate


# ---------------------------------------------------------------- NaN sensor data
@pytest.fixture
def assembled_env(world):
    base = WheelchairEnv(world=world, task={"reset_mode": "eval"}, seed=0)
    from torchrl.envs import TransformedEnv

    env = TransformedEnv(base, ObservationAssembler(autonomous_observation()))
    yield env
    env.close()


@pytest.mark.parametrize("key, index", [("sonar", 3), ("velocity", 1), ("imu", 1)])
def test_nan_sensor_data_raises_naming_the_key(assembled_env, monkeypatch, key, index):
    env = assembled_env
    td = env.reset()
    assert td["observation"].shape == (16,)
    sim = env.base_env.sim
    real_step = sim.step

    def corrupted(action):
        reading = real_step(action)
        reading[key] = np.array(reading[key], dtype=float)
        reading[key][index] = math.nan
        return reading

    monkeypatch.setattr(sim, "step", corrupted)
    td["action"] = torch.tensor([0.5, 0.0])
    with pytest.raises(ValueError) as info:
        env.step(td)
    assert "NaN" in str(info.value) and repr(key) in str(info.value)


def test_observation_in_unit_box(assembled_env):
    td = assembled_env.reset()
    for _ in range(5):
        td["action"] = torch.tensor([1.0, 0.3])
        td = assembled_env.step(td)["next"]
        obs = td["observation"]
        assert torch.isfinite(obs).all() and (obs >= 0).all() and (obs <= 1).all()


def test_write_text_atomic_keeps_the_old_file_whole_when_a_write_fails(tmp_path, monkeypatch):
    """wcrl.checkpoint.write_text_atomic (provenance, configs, the manifest): the new text replaces the
    file only once fully written; a failure mid-write leaves the old text and no temp file."""
    from wcrl import checkpoint

    path = tmp_path / "provenance.json"
    checkpoint.write_text_atomic('{"a": 1}', path)
    assert path.read_text() == '{"a": 1}'

    def fail(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(checkpoint.os, "fsync", fail)
    with pytest.raises(OSError, match="disk full"):
        checkpoint.write_text_atomic('{"a": 2, "b": "lost"}', path)
    assert path.read_text() == '{"a": 1}'
    assert sorted(p.name for p in tmp_path.iterdir()) == ["provenance.json"]
