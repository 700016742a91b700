"""Shared control end to end on tiny budgets: train an assistive model (UC-SAC, SAC + agreeability)
with a simulated user in its world, resume it with the user's random stream restored, evaluate it
on the combined WST scenario (wcrl.evaluate_shared), and the showcase."""
from __future__ import annotations

import json

import pytest
import torch

from wcrl.checkpoint import load_checkpoint
from wcrl.config import compose
from wcrl.evaluate_shared import evaluate_user
from wcrl.train import Trainer, seeded_transforms, train

# the tiny budget of tests/conftest.py, shorter, with the laggy user in the assist world (procedural buildings)
ASSIST = ["+experiment=assist", "user=laggy", "train.total_steps=120", "train.init_random_steps=40", "train.batch_size=16",
          "train.eval_every=120", "train.checkpoint_every=60", "world.max_steps=40"]


@pytest.fixture(scope="module", params=["uc_sac", "sac_agreeability"])
def trained(request, tmp_path_factory, tiny_cfg):
    run_dir = tmp_path_factory.mktemp(request.param)
    cfg = tiny_cfg(*ASSIST, f"algo={request.param}")
    out = train(cfg, run_dir)
    return request.param, cfg, run_dir, out


@pytest.mark.slow
def test_assistive_training_runs_and_stores_user_keys(trained):
    algo, cfg, run_dir, out = trained
    assert out["step"] == 120 and out["updates"] > 0
    ckpt = load_checkpoint(run_dir / "checkpoints" / "last.pt")
    assert ckpt["algo"] == algo
    assert len(ckpt["transform_rng"]) == 2  # the autonomous user's sampling and the laggy noise
    if algo == "uc_sac":
        t = Trainer(cfg, run_dir / "probe")
        try:
            keys = set(map(str, t.loss.in_keys))
        finally:
            t.close()
        assert {"user_prior_loc", "user_prior_scale", "risk"} <= keys


@pytest.mark.slow
def test_resume_restores_the_users_random_stream(trained, tmp_path):
    algo, cfg, run_dir, _ = trained
    cfg = cfg.copy()
    cfg.train.resume = str(run_dir / "checkpoints" / "last.pt")
    t = Trainer(cfg, tmp_path / "resumed")
    try:
        saved = load_checkpoint(run_dir / "checkpoints" / "last.pt")["transform_rng"]
        got = [g.generator.get_state() for g in seeded_transforms(t.env)]
        assert len(got) == len(saved) and all(torch.equal(a, b) for a, b in zip(got, saved))
    finally:
        t.close()


@pytest.mark.slow
def test_evaluate_assistive_model_on_the_combined_scenario(trained):
    algo, _, run_dir, _ = trained
    cfg = compose("evaluate_shared", [f"assist={run_dir / 'checkpoints' / 'last.pt'}", "eval.episodes=2",
                                      "eval.num_envs=2", "eval.max_steps=30"])
    s, rows = evaluate_user(cfg, "shaky")
    assert s["assist"] == algo and s["user"] == "shaky" and len(rows) == 2
    assert 0.0 <= s["agreeability"] <= 1.0 and 0.0 <= s["success_rate"] <= 1.0
    assert rows[0]["n_goals"] == 11


@pytest.mark.slow
def test_evaluate_refuses_an_autonomous_checkpoint():
    cfg = compose("evaluate_shared", ["assist=policies/sac_wst/policy.pt", "eval.episodes=1"])
    with pytest.raises(ValueError, match="not a shared-control model"):
        evaluate_user(cfg, "laggy")


@pytest.mark.slow
def test_showcase_writes_the_comparison(trained, tmp_path):
    algo, _, run_dir, _ = trained
    if algo != "uc_sac":
        pytest.skip("one showcase run is enough")
    from wcrl.showcase import showcase

    cfg = compose("showcase", [f"assist={run_dir / 'checkpoints' / 'last.pt'}", "episodes=1", "eval.num_envs=1",
                               "eval.max_steps=20"])
    summary = showcase(cfg, tmp_path)
    assert [s["assist"].split(" ")[0] for s in summary] == ["unassisted", "assisted"]
    assert (tmp_path / "comparison.md").read_text().count("| laggy |") == 2
    assert (tmp_path / "trajectories.png").stat().st_size > 10_000
    assert json.loads(json.dumps(summary[0]["success_rate"])) >= 0.0


@pytest.mark.slow
def test_export_of_an_assistive_model_matches_the_policy(trained, tmp_path):
    """TorchScript export of a shared-control model: same deterministic action as the TorchRL policy
    on the 17-value observations of a rollout, and the io spec names the shared-control entries."""
    algo, _, run_dir, _ = trained
    if algo != "uc_sac":
        pytest.skip("one export is enough")
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from wcrl.export import export_torchscript, load_for_export

    ckpt = run_dir / "checkpoints" / "last.pt"
    path = export_torchscript(ckpt, tmp_path / "policy.ts")
    io = json.loads((tmp_path / "policy_io.json").read_text())
    assert [e["key"] for e in io["observation"]["entries"]] == ["sonar", "velocity", "user_action", "risk"]
    ts = torch.jit.load(str(path))
    _, env, policy, _ = load_for_export(ckpt)
    try:
        with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
            td = env.rollout(10, policy)
            assert td["observation"].shape[-1] == 17
            assert torch.allclose(ts(td["observation"]), td["action"], atol=1e-5)
    finally:
        env.close()


@pytest.mark.parametrize("user,delta", [pytest.param("shaky", 0.3, marks=pytest.mark.slow), ("laggy", 0.5),
                                        pytest.param("twitchy", 1.2, marks=pytest.mark.slow),
                                        pytest.param("optimal", 0.5, marks=pytest.mark.slow)])
def test_assist_experiment_composes_per_user_target_divergence(user, delta):
    """`-m +experiment=assist user=shaky,laggy,twitchy` (Table 4.1): each job is UC-SAC in the procedural buildings
    on the shared-control task with the user's delta of Table 4.1 as the loss's target divergence."""
    from omegaconf import OmegaConf

    cfg = compose("train", ["+experiment=assist", f"user={user}"])
    assert cfg.algo.name == "uc_sac" and cfg.world.name == "procedural" and cfg.task.reward.mode == "shared_control"
    assert OmegaConf.to_container(cfg, resolve=True)["algo"]["loss"]["delta"] == pytest.approx(delta)
    assert cfg.user.name == user
