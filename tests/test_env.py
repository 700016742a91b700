"""The TorchRL env: specs in every world, batching (native, SerialEnv, ParallelEnv), observation
assembly per sensors config, the gymnasium wrapper and the main job."""
from __future__ import annotations

import json

import pytest
import torch
from torchrl.envs import ParallelEnv, SerialEnv
from torchrl.envs.utils import check_env_specs

from wcrl.config import compose
from wcrl.envs import WheelchairEnv, make_env
from wcrl.envs.factory import make_batched_env
from wcrl.sim.world import available_worlds

WORLDS = ["wst_train", "wst_unseen", "arena", "real_circuit"]


def test_all_thesis_worlds_ship():
    assert set(WORLDS) <= set(available_worlds())


@pytest.mark.parametrize("world", [w if w == "wst_train" else pytest.param(w, marks=pytest.mark.slow) for w in WORLDS])
def test_check_env_specs_every_world(world):
    env = make_env(compose("config", [f"world={world}"]))
    check_env_specs(env, seed=0)
    td = env.rollout(20, break_when_any_done=False)
    assert td["observation"].shape == (20, 16)
    assert ((td["observation"] >= 0) & (td["observation"] <= 1)).all()
    env.close()


@pytest.mark.slow
@pytest.mark.parametrize("world", WORLDS)
def test_check_env_specs_serial_env(world):
    env = make_batched_env(compose("config", [f"world={world}"]), num_envs=2, parallel=False)
    assert isinstance(env, SerialEnv)
    check_env_specs(env, seed=0)
    env.close()


@pytest.mark.slow
def test_check_env_specs_parallel_env():
    env = make_batched_env(compose("config", ["world=wst_train"]), num_envs=2, parallel=True)
    assert isinstance(env, ParallelEnv)
    check_env_specs(env, seed=0)
    td = env.rollout(10, break_when_any_done=False)
    assert td.batch_size == (2, 10)
    # one PyBullet client per worker, seeded seed + i: the two chairs start differently
    assert not torch.equal(td["true_pose"][0, 0], td["true_pose"][1, 0])
    env.close()


@pytest.mark.slow
@pytest.mark.parametrize("world", ["wst_train", "arena"])
def test_native_batched_env(world):
    env = make_env(compose("config", [f"world={world}"]), num_envs=3)
    assert env.batch_size == (3,)
    check_env_specs(env, seed=0)
    td = env.rollout(15, break_when_any_done=False)
    assert td.batch_size == (3, 15)
    assert td["observation"].shape == (3, 15, 16)
    env.close()


def test_native_batched_partial_reset_keeps_other_chairs():
    env = WheelchairEnv("wst_train", num_envs=2, seed=1)
    td = env.reset()
    td["action"] = torch.tensor([[0.5, 0.0], [0.5, 0.0]])
    nxt = env.step(td)["next"]
    reset = env.reset(nxt.clone().set("_reset", torch.tensor([[True], [False]])))
    assert torch.equal(reset["true_pose"][1], nxt["true_pose"][1])  # chair 1 untouched
    assert not torch.equal(reset["true_pose"][0], nxt["true_pose"][0])  # chair 0 re-spawned
    env.close()


@pytest.mark.slow
@pytest.mark.parametrize(
    "sensors, size, key",
    [("sonar", 16, "sonar"), ("no_imu", 15, "sonar"), ("history2", 48, "sonar"), ("lidar", 96, "lidar")],
)
def test_sensor_configs_assemble_observation(sensors, size, key):
    env = make_env(compose("config", [f"sensors={sensors}"]))
    assert env.observation_spec["observation"].shape == (size,)
    assert key in env.observation_spec.keys()
    check_env_specs(env, seed=0)
    env.close()


def test_observation_is_normalised_raw_keys():
    """The 16 values are the raw keys mapped to [0, 1] (Sec. 3.4.1)."""
    env = make_env(compose("config"))
    td = env.reset()
    obs, sonar = td["observation"], td["sonar"]
    torch.testing.assert_close(obs[:11], sonar / 3.0)
    v, w = td["velocity"]
    torch.testing.assert_close(obs[11], (v + 0.67) / 1.34)
    torch.testing.assert_close(obs[12], (w + 1.3) / 2.6)
    dist, heading = td["goal"]
    torch.testing.assert_close(obs[13], torch.clamp(dist / 10.0, 0, 1))
    torch.testing.assert_close(obs[14], (heading + torch.pi) / (2 * torch.pi))
    pitch = td["imu"][1]
    torch.testing.assert_close(obs[15], (pitch + torch.pi / 6) / (torch.pi / 3))
    env.close()


@pytest.mark.slow
def test_shared_control_reward_mode():
    env = make_env(compose("config", ["task=shared_control", "world=arena"]))
    td = env.reset()
    td["action"] = torch.tensor([0.5, 0.0])
    r = env.step(td)["next", "reward"].item()
    assert r != pytest.approx(-0.1)  # not the autonomous time penalty
    env.close()


@pytest.mark.slow
def test_gymnasium_checker_passes():
    from gymnasium.utils.env_checker import check_env

    from wcrl.envs.gym_wrapper import WheelchairGymEnv

    env = WheelchairGymEnv(compose("config"))
    check_env(env, skip_render_check=True)
    obs, info = env.reset(seed=4)
    assert obs.shape == (16,) and "sonar" in info
    env.close()


@pytest.mark.slow
def test_main_job_writes_picture_and_metrics(tmp_path):
    from wcrl.drive import drive

    cfg = compose("drive", ["drive.scenarios=[sc2]", "world.max_steps=300"])
    rows = drive(cfg, tmp_path)
    assert (tmp_path / "trajectories.png").stat().st_size > 10_000
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved == json.loads(json.dumps(rows))
    assert rows[0]["steps"] <= 300 and rows[0]["goals_reached"] >= 1  # the first subgoal is near
    assert "| scenario |" in (tmp_path / "metrics.md").read_text()


def test_stored_action_repeat_1_loads_and_more_is_refused():
    """task.action_repeat (the 5 Hz decision-period experiment) was removed: a stored config's
    ``action_repeat: 1`` (checkpoints written while it existed, policies/generalist) is dropped on load;
    k > 1 raises a clear error naming the removed option."""
    from wcrl.tasks.navigation import TaskConfig

    assert TaskConfig.from_mapping({"action_repeat": 1, "crash_range": 0.05}) == TaskConfig()
    with pytest.raises(ValueError, match="task.action_repeat=4: the option was removed"):
        TaskConfig.from_mapping({"action_repeat": 4})
    with pytest.raises(ValueError, match="removed"):
        make_env(compose("config", ["+task.action_repeat=4"]), num_envs=1, seed=0)
