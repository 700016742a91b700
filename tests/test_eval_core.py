"""The evaluation core (wcrl.eval) and the stored-config upgrade (wcrl.config.lift_task_keys)."""
from __future__ import annotations

import math
from pathlib import Path

import pytest
import torch
from omegaconf import OmegaConf

from wcrl.config import compose, lift_task_keys

ROOT = Path(__file__).resolve().parents[1]
NESTED = {
    "task": {"task": {"crash_range": 0.05, "overturn_deg": 30.0}, "reward": {"mode": "autonomous"}, "prior": {"scale": 0.3}},
    "sensors": {"observation": [{"key": "imu", "low": "${neg:${deg2rad:${task.task.overturn_deg}}}",
                                 "high": "${deg2rad:${oc.select:task.task.overturn_deg,30}}"}]},
}


def test_lift_task_keys_moves_the_options_and_renames_interpolations():
    for given in (NESTED, OmegaConf.create(NESTED)):
        out = lift_task_keys(given)
        plain = OmegaConf.to_container(out, resolve=True) if OmegaConf.is_config(out) else OmegaConf.to_container(
            OmegaConf.create(out), resolve=True)
        assert plain["task"] == {"crash_range": 0.05, "overturn_deg": 30.0, "reward": {"mode": "autonomous"}, "prior": {"scale": 0.3}}
        assert plain["sensors"]["observation"][0]["low"] == pytest.approx(-math.radians(30.0))
        assert plain["sensors"]["observation"][0]["high"] == pytest.approx(math.radians(30.0))
    assert NESTED["task"]["task"]["crash_range"] == 0.05  # the input is not changed
    current = compose("train")
    assert lift_task_keys(current) is current  # the current layout comes back as it is
    assert "task" not in current.task and current.task.crash_range == 0.05


def test_shipped_checkpoints_read_in_the_current_layout():
    from wcrl.eval import open_checkpoint

    stored = open_checkpoint(ROOT / "policies" / "sac_wst" / "policy.pt")
    assert "task" not in stored.cfg.task and stored.cfg.task.crash_range == 0.05
    imu = OmegaConf.to_container(stored.cfg.sensors.observation, resolve=True)[-1]
    assert imu["high"] == pytest.approx(math.radians(stored.cfg.task.overturn_deg))


@pytest.mark.slow
def test_make_env_accepts_a_stored_config_of_the_nested_layout():
    from wcrl.envs import make_env

    cfg = OmegaConf.to_container(compose("config", ["task.max_steps=7", "task.crash_range=0.04"]), resolve=False)
    task = cfg["task"]
    cfg["task"] = {"task": {k: v for k, v in task.items() if k != "reward"}, "reward": task["reward"]}
    text = OmegaConf.to_yaml(OmegaConf.create(cfg)).replace("${task.overturn_deg}", "${task.task.overturn_deg}")
    env = make_env(OmegaConf.create(text))
    try:
        assert env.base_env.task.max_steps == 7 and env.base_env.task.cfg.crash_range == 0.04
    finally:
        env.close()


def test_a_run_folder_of_the_nested_layout_reads_as_the_current_one(tmp_path):
    import yaml

    from wcrl.reproduce.runs import load_run

    (tmp_path / ".hydra").mkdir()
    (tmp_path / "checkpoints").mkdir()
    (tmp_path / ".hydra" / "config.yaml").write_text(yaml.safe_dump(NESTED))
    run = load_run(tmp_path, tmp_path)
    assert run.config["task"]["crash_range"] == 0.05 and "task" not in run.config["task"]


def test_one_loop_for_a_scripted_driver_and_a_policy():
    from wcrl.drivers import RandomDriver
    from wcrl.envs import make_env
    from wcrl.eval import METRICS, DriverPolicy, episode_metrics, run_episodes

    env = make_env(compose("config", ["world.max_steps=25", "task.reset_mode=eval"]))
    try:
        env.set_seed(0)
        picked = []
        eps = run_episodes(env, DriverPolicy(RandomDriver(1)), 2, before_episode=lambda i: picked.append(i))
        assert picked == [0, 1] and [e.index for e in eps] == [0, 1]
        m = episode_metrics(eps[0], 0.05, 25)
        assert set(m) == set(METRICS) and m["steps"] == eps[0].steps <= 25 and m["agreeability"] is None
        assert m["end"] in ("crash", "success", "overturn", "max_steps", "stuck")
        assert eps[0].path_xy.shape == (m["steps"] + 1, 2) and m["time_s"] == pytest.approx(0.05 * m["steps"])
        m32 = episode_metrics(eps[0], 0.05, 25, precision="float32")
        assert m32["reward"] == pytest.approx(m["reward"], rel=1e-5) and m32["steps"] == m["steps"]
    finally:
        env.close()


@pytest.mark.slow
def test_batched_episodes_are_the_first_to_finish():
    from wcrl.envs import make_env, user_passthrough_policy
    from wcrl.eval import episode_metrics, run_episodes

    cfg = compose("train", ["task=shared_control", "user=laggy", "task.max_steps=12"])
    env = make_env(cfg, seed=0, num_envs=3)
    try:
        eps = run_episodes(env, user_passthrough_policy(), 4)
        assert [e.index for e in eps] == [0, 1, 2, 3] and all(e.steps <= 12 for e in eps)
        m = episode_metrics(eps[0], 0.05, 12, agreeability_k=1.0)
        assert m["agreeability"] == pytest.approx(1.0)  # the user's command is executed
        assert torch.equal(eps[0].root["action"], eps[0].root["user_action"])
    finally:
        env.close()


@pytest.mark.slow
def test_episodes_keep_the_world_they_ran_in():
    """world=procedural: each chair has its own building, redrawn here every episode; an Episode keeps
    the one it ran in (what wcrl.evaluate draws it over), not the env's world at the end."""
    from wcrl.envs import make_env
    from wcrl.eval import run_episodes

    cfg = compose("config", ["world=procedural", "world.max_steps=8", "world.generator.regenerate_every=1"])
    env = make_env(cfg, seed=0, num_envs=2)
    try:
        env.set_seed(0)
        base = env.base_env
        seen = []  # the chairs' worlds after each reset, in order

        def policy(td):
            seen.extend(task.world for task in base.tasks if not any(task.world is w for w in seen))
            return td.set("action", torch.zeros(2, 2))

        eps = run_episodes(env, policy, 4)
        assert [e.env_index for e in eps] == [0, 1, 0, 1] and all(e.steps == 8 for e in eps)
        worlds = [e.world for e in eps]
        assert all(any(w is s for s in seen) for w in worlds)  # a world a chair was in ...
        assert len({id(w) for w in worlds}) == 4  # ... each episode its own (two chairs, regenerate_every=1)
        assert worlds[2] is not base.tasks[0].world  # chair 0 has moved on since: the env's world is not its
        for e in eps:
            (x0, y0, x1, y1), (x, y) = e.world.bounds, e.path_xy[0]
            assert x0 <= x <= x1 and y0 <= y <= y1 and e.arena is None
    finally:
        env.close()
