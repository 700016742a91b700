"""The shared-control env (Sec. 4.2, 4.3.3, 4.4): make_env(task=shared_control), the frozen
autonomous user, seeding, the agreeability reward (Eq. 4.15) and the no-assistance policy."""
from __future__ import annotations

import math
import os
import re

import pytest
import torch
from omegaconf import OmegaConf
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, check_env_specs, set_exploration_type

from wcrl.checkpoint import CheckpointError
from wcrl.config import compose
from wcrl.envs import AgreeabilityReward, AutonomousUser, make_env, user_passthrough_policy
from wcrl.envs.factory import make_batched_env
from wcrl.envs.shared_control import derive_seed

CKPT = "policies/generalist/policy.pt"  # the default user (conf/task/shared_control.yaml)
V_MAX, W_MAX = 0.67, 1.3


def _cfg(world="arena", user="laggy", max_steps=30, extra=()):
    return compose("train", ["task=shared_control", f"world={world}", f"user={user}", f"task.max_steps={max_steps}", *extra])


@pytest.fixture(scope="module")
def cfg():
    return _cfg()


def _close(env):
    try:
        env.close()
    except Exception:
        pass


@pytest.mark.parametrize("world,num_envs", [pytest.param("arena", None, marks=pytest.mark.slow), ("arena", 2),
                                            pytest.param("wst_train", None, marks=pytest.mark.slow),
                                            pytest.param("wst_train", 2, marks=pytest.mark.slow)])
def test_check_env_specs(world, num_envs):
    env = make_env(_cfg(world, max_steps=10), seed=0, num_envs=num_envs)
    try:
        check_env_specs(env, seed=0)
        td = env.rollout(3)
        assert td.shape == ((3,) if num_envs is None else (num_envs, 3))
    finally:
        _close(env)


def test_observation_is_17_values_without_goal(cfg):
    env = make_env(cfg, seed=1)
    try:
        obs_t = env.transform[-1]
        assert set(obs_t.in_keys) == {"sonar", "velocity", "user_action", "risk"}  # no goal, no imu
        td = env.rollout(8)
        for sub in (td, td["next"]):
            obs = sub["observation"]
            assert obs.shape[-1] == 17 and (obs >= 0).all() and (obs <= 1).all()
            # the user part is the noisy command, denormalised from [0, 1] to [-1, 1]
            torch.testing.assert_close(obs[..., 13:15] * 2 - 1, sub["user_action"], atol=1e-6, rtol=0)
            torch.testing.assert_close(obs[..., 15:17], sub["risk"], atol=1e-6, rtol=0)
            torch.testing.assert_close(obs[..., :11], (sub["sonar"] / 3.0).clamp(0, 1), atol=1e-6, rtol=0)
            vel = torch.tensor([V_MAX, W_MAX])
            torch.testing.assert_close(obs[..., 11:13], ((sub["velocity"] + vel) / (2 * vel)).clamp(0, 1), atol=1e-6, rtol=0)
        # ... not the clean command (the laggy user's commands differ from it here)
        assert not torch.equal(td["next", "user_action"], td["next", "user_action_clean"])
        # the goal does not enter the agent's observation, only the user's
        nxt = td["next"][-1].clone()
        nxt["goal"] = nxt["goal"] + 1.0
        torch.testing.assert_close(obs_t._assemble(nxt), td["next", "observation"][-1])
        assert td["next", "user_observation"].shape[-1] == 16
        # the keys of Sec. 4.3: prior and risk in range
        assert ((td["next", "risk"] >= 0) & (td["next", "risk"] <= 1)).all()
        torch.testing.assert_close(td["next", "user_prior_loc"], td["next", "user_action"])
        assert torch.allclose(td["next", "user_prior_scale"], torch.tensor(0.3))
    finally:
        _close(env)


@pytest.mark.slow
def test_deterministic_user_matches_shipped_policy():
    from wcrl.evaluate import load_policy

    env = make_env(_cfg(extra=["task.user_model.deterministic=true", "user=optimal"]), seed=2)
    pol_env, policy, _ = load_policy(CKPT)
    try:
        td = env.rollout(10)
        user_obs = torch.cat([td["user_observation"], td["next", "user_observation"][-1:]])
        clean = torch.cat([td["user_action_clean"], td["next", "user_action_clean"][-1:]])
        with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
            ref = policy(TensorDict({"observation": user_obs}, [len(user_obs)]))["action"]
        torch.testing.assert_close(clean, ref, atol=1e-6, rtol=0)
        # the optimal user passes the command through unchanged
        assert torch.equal(td["user_action"], td["user_action_clean"])
        # the user observation is the autonomous env's observation of the same raw keys
        user = env.transform[0]
        assert isinstance(user, AutonomousUser) and user.deterministic
        pol_obs = pol_env.transform[0]._assemble(td["next"])
        torch.testing.assert_close(pol_obs, td["next", "user_observation"])
    finally:
        _close(env)
        _close(pol_env)


@pytest.mark.slow
def test_autonomous_user_is_frozen_and_stochastic(cfg):
    env = make_env(cfg, seed=0)
    try:
        user = env.transform[0]
        assert list(user.parameters()) == [] and list(env.parameters()) == []
        assert not any(k.startswith("_net") for k in user.state_dict())
        assert all(not p.requires_grad for p in user._net.parameters())
        obs = torch.rand(500, 16, generator=torch.Generator().manual_seed(0))
        det = user.command(obs, deterministic=True)
        a, b = user.command(obs), user.command(obs)
        assert not torch.equal(a, b) and not torch.equal(a, det)
        assert (a.abs() <= 1).all()
        # samples are tanh(loc + scale eps): unbiased in pre-tanh space around loc, where tanh does not
        # saturate in float32 (random observations drive some pre-tanh means far out: |loc| > 3 for 12-19 %
        # of the values with the 4.65M generalist)
        loc, scale = user._net(obs)
        z = (torch.atanh(a.clamp(-1 + 1e-6, 1 - 1e-6)) - loc) / scale
        inside = loc.abs() < 3
        assert inside.float().mean() > 0.5
        assert abs(z[inside].mean().item()) < 0.15 and abs(z[inside].std().item() - 1) < 0.15
    finally:
        _close(env)


def _user_actions(env, steps=25):
    # the user drives (a random policy would draw from the global torch RNG)
    td = env.rollout(steps, user_passthrough_policy(), break_when_any_done=False)
    return torch.cat([td["user_action"], td["next", "user_action"]]), torch.cat([td["user_action_clean"], td["next", "user_action_clean"]])


@pytest.mark.slow
def test_seeding_reproduces(cfg):
    e1, e2, e3 = make_env(cfg, seed=5), make_env(cfg, seed=5), make_env(cfg, seed=6)
    try:
        u1, c1 = _user_actions(e1)
        u2, c2 = _user_actions(e2)
        u3, c3 = _user_actions(e3)
        assert torch.equal(u1, u2) and torch.equal(c1, c2)
        assert not torch.equal(c1, c3) and not torch.equal(u1, u3)
        # set_seed reseeds the user's transforms too: the same episode, the same commands
        e1.set_seed(5)
        u4, c4 = _user_actions(e1)
        assert torch.equal(u4, u1) and torch.equal(c4, c1)
        # the user's sampling and its noise draw from distinct streams
        user, noise = e1.transform[0], e1.transform[1]
        assert user.seed != noise.seed and user.seed == derive_seed(5, 1)
        assert user.seed != e3.transform[0].seed and noise.seed != e3.transform[1].seed
    finally:
        for e in (e1, e2, e3):
            _close(e)


def test_batched_partial_reset(cfg):
    env = make_env(cfg, seed=0, num_envs=3)
    try:
        td = env.reset()
        td = env.rand_step(td)
        from torchrl.envs.utils import step_mdp

        td = step_mdp(td)
        before = td["user_action_clean"].clone()
        td["_reset"] = torch.tensor([[False], [True], [False]])
        out = env.reset(td)
        assert out["user_action_clean"].shape == (3, 2)
        assert torch.equal(out["user_action_clean"][[0, 2]], before[[0, 2]])
    finally:
        _close(env)


@pytest.mark.slow
def test_make_batched_env(cfg):
    env = make_batched_env(cfg, 2, parallel=False, seed=3)
    try:
        td = env.rollout(3)
        assert td.shape == (2, 3) and td["next", "observation"].shape == (2, 3, 17)
        assert not torch.equal(td[0]["next", "user_action"], td[1]["next", "user_action"])
    finally:
        _close(env)


@pytest.mark.slow
def test_user_null_and_bad_checkpoint():
    with pytest.raises(ValueError, match=re.escape("shared control needs a simulated user: user=optimal|shaky|laggy|twitchy")):
        make_env(_cfg(user="none"))
    cfg = OmegaConf.to_container(_cfg(), resolve=True)
    cfg["user"] = None
    with pytest.raises(ValueError, match="simulated user"):
        make_env(cfg)
    with pytest.raises(CheckpointError, match="no_such_policy.pt"):
        make_env(_cfg(extra=["task.user_model.checkpoint=policies/no_such_policy.pt"]))
    with pytest.raises(CheckpointError, match="/nonexistent/p.pt"):
        AutonomousUser("/nonexistent/p.pt")


def test_checkpoint_path_from_any_cwd(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a Hydra run dir, say: the relative path falls back to the project root
    user = AutonomousUser(CKPT)
    assert os.path.isabs(user.checkpoint) and user.checkpoint.endswith(CKPT)


@pytest.mark.slow
def test_user_metadata_and_compose():
    cfg = compose("train", ["task=shared_control", "world=arena", "user=laggy"])
    assert cfg.user.name == "laggy" and cfg.user.target_divergence == 0.5
    assert {u: compose("train", ["task=shared_control", f"user={u}"]).user.target_divergence
            for u in ("shaky", "twitchy", "optimal")} == {"shaky": 0.3, "twitchy": 1.2, "optimal": 0.5}
    env = make_env(cfg, num_envs=2)
    try:
        from wcrl.envs.users import LaggyUser

        noise = env.transform[1]
        assert isinstance(noise, LaggyUser) and noise.p == 0.55
        assert env.observation_spec["observation"].shape == (2, 17)
    finally:
        _close(env)


def test_agreeability_reward_hand_built():
    t = AgreeabilityReward(k=2.0, weight=0.5)
    a_h = torch.tensor([[0.5, -0.5], [1.0, 0.0]])
    a = torch.tensor([[0.5, -0.5], [0.7, 0.4]])
    td = TensorDict({"user_action": a_h, "action": a}, [2])
    nxt = TensorDict({"reward": torch.tensor([[1.0], [-1.0]])}, [2])
    out = t._step(td, nxt)
    psi = torch.tensor([[1.0], [math.exp(-2.0 * 0.5)]])  # ||(0.3, -0.4)|| = 0.5
    torch.testing.assert_close(out["agreeability"], psi)
    torch.testing.assert_close(out["reward"], torch.tensor([[1.0], [-1.0]]) + 0.5 * psi)
    # the executed action is clipped as the env clips it
    out = t._step(TensorDict({"user_action": torch.tensor([[1.0, 0.0]]), "action": torch.tensor([[3.0, 0.0]])}, [1]),
                  TensorDict({"reward": torch.zeros(1, 1)}, [1]))
    torch.testing.assert_close(out["agreeability"], torch.ones(1, 1))


@pytest.mark.slow
def test_agreeability_in_train_env():
    from wcrl.train import make_train_env

    cfg = _cfg(max_steps=10, extra=["algo=sac_agreeability"])
    env = make_train_env(cfg, None, 0)
    try:
        check_env_specs(env, seed=0)
        td = env.rollout(5)
        psi = td["next", "agreeability"]
        d = (td["user_action"] - td["action"].clamp(-1, 1)).norm(dim=-1, keepdim=True)
        torch.testing.assert_close(psi, torch.exp(-d))
    finally:
        _close(env)


def test_passthrough_policy_executes_user_command(cfg):
    env = make_env(cfg, seed=4)
    try:
        td = env.rollout(10, user_passthrough_policy())
        assert torch.equal(td["action"], td["user_action"])
        # the observation the agent would see carries the same command
        torch.testing.assert_close(td["observation"][..., 13:15] * 2 - 1, td["action"], atol=1e-6, rtol=0)
        # the chair moved as commanded (not a zero-action rollout)
        assert td["next", "velocity"].abs().sum() > 0
    finally:
        _close(env)


def test_user_checkpoint_trained_at_5hz_is_refused(tmp_path):
    """task.action_repeat was removed: a user-model checkpoint trained with action_repeat 4 raises a
    clear error naming the option; the default user (its stored config has action_repeat: 1 or none) loads."""
    from wcrl.checkpoint import load_checkpoint, save_checkpoint

    ckpt = load_checkpoint(CKPT)
    cfg = OmegaConf.create(ckpt["config"])
    assert OmegaConf.select(cfg, "task.action_repeat", default=1) == 1
    cfg.task.action_repeat = 4
    payload = {k: v for k, v in ckpt.items() if k != "sha256"}
    payload["config"] = OmegaConf.to_yaml(cfg)
    slow = tmp_path / "user_5hz.pt"
    save_checkpoint(payload, slow)
    with pytest.raises(ValueError, match="task.action_repeat=4: the option was removed"):
        AutonomousUser(slow)
    assert AutonomousUser(CKPT).obs_dim == 16
