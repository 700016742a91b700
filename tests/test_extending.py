"""docs/extending.md's worked user example works: a simulated user defined through the public base
class and the registry drives in the shared-control env and through the shared-control evaluation."""
from __future__ import annotations

import pytest
import torch

from wcrl.envs.users import SimulatedUser, available_users, load_user, register_user


class ClumsyUser(SimulatedUser):
    """docs/extending.md's example: with probability ``p`` per step the user hesitates, sending the
    command scaled by ``slow``."""

    def __init__(self, p: float = 0.3, slow: float = 0.3, seed: int | None = 0, in_key: str = "user_action_clean",
                 out_key: str = "user_action"):
        super().__init__(seed=seed, in_key=in_key, out_key=out_key)
        self.p, self.slow = float(p), float(slow)

    def corrupt(self, clean: torch.Tensor, prev: torch.Tensor) -> torch.Tensor:
        hesitate = self.rand(clean.shape[:-1], clean.device) < self.p
        return torch.where(hesitate.unsqueeze(-1), clean * self.slow, clean)


@pytest.fixture
def clumsy(monkeypatch):
    """``clumsy_test`` registered for this test only (the registry and the allowlist restored after)."""
    import wcrl.envs.users as users
    import wcrl.safe_config as safe_config

    monkeypatch.setattr(users, "_REGISTRY", dict(users._REGISTRY))
    monkeypatch.setattr(safe_config, "ALLOWED_TARGETS", set(safe_config.ALLOWED_TARGETS))
    register_user("clumsy_test", ClumsyUser, config={"p": 0.5, "slow": 0.25, "target_divergence": 0.5, "seed": 0})
    return "clumsy_test"


def test_a_registered_user_is_listed_and_configured(clumsy):
    from wcrl.evaluate_shared import USERS, load_user_config

    assert clumsy in available_users() and clumsy in USERS and "laggy" in USERS
    cfg = load_user(clumsy)
    assert cfg._target_ == f"{__name__}.ClumsyUser" and cfg.p == 0.5 and cfg.name == clumsy
    assert load_user_config(clumsy) == cfg
    with pytest.raises(TypeError, match="not a SimulatedUser"):
        register_user("nope", dict)


@pytest.mark.slow
def test_the_user_drives_in_the_shared_control_env(clumsy):
    from omegaconf import OmegaConf

    from wcrl.config import compose
    from wcrl.envs import make_env, user_passthrough_policy

    cfg = compose("train", ["task=shared_control", "world=wst_train", "task.max_steps=30"])
    OmegaConf.set_struct(cfg, False)
    cfg.user = load_user(clumsy)
    env = make_env(cfg, seed=3, num_envs=2)
    try:
        users = [t for t in env.transform if isinstance(t, ClumsyUser)]
        assert len(users) == 1 and users[0].slow == 0.25
        td = env.reset()
        hesitated = 0
        for _ in range(10):
            td["action"] = td["user_action"].clone()  # the user drives alone
            td = env.step(td)["next"]
            clean, sent = td["user_action_clean"], td["user_action"]
            slow = torch.isclose(sent, clean * 0.25).all(-1) & ~torch.isclose(sent, clean).all(-1)
            assert bool((torch.isclose(sent, clean).all(-1) | slow).all())  # passed through or scaled, nothing else
            hesitated += int(slow.sum())
        assert 0 < hesitated < 20  # p = 0.5 over 2 chairs x 10 steps
        alone = user_passthrough_policy()
        env.set_seed(3)  # the same seed replays the user's draws
        a = env.rollout(5, alone, break_when_any_done=False)["next", "user_action"]
        env.set_seed(3)
        b = env.rollout(5, alone, break_when_any_done=False)["next", "user_action"]
        assert torch.equal(a, b)
    finally:
        env.close()


@pytest.mark.slow
def test_the_user_runs_through_the_shared_control_evaluation(clumsy):
    from wcrl.config import compose
    from wcrl.evaluate_shared import evaluate_user

    cfg = compose("evaluate_shared", ["assist=none", "eval.episodes=2", "eval.num_envs=2", "eval.max_steps=20"])
    summary, rows = evaluate_user(cfg, clumsy)
    assert summary["user"] == clumsy and len(rows) == 2 and summary["agreeability"] == pytest.approx(1.0)
