"""Scripted demonstrations for training (wcrl.demos, ``train.demos``): the path ahead of a training
start, the follower's episodes in the training env, the mixed batches of the training loop, and the
configuration errors."""
from __future__ import annotations


import pytest
import torch

from wcrl.config import compose
from wcrl.demos import collect_demos, demo_env_config, path_ahead
from wcrl.sim.world import load_world
from wcrl.train import Trainer

KEYS = ["observation", "action", ("next", "reward"), ("next", "done"), ("next", "terminated"), ("next", "observation")]


def test_path_ahead_starts_at_the_start_and_skips_the_stretch_behind():
    sc2 = load_world("wst_train").scenario("sc2")
    path = [tuple(p) for p in sc2.path]
    # a start between (12.33, 3.24) and (13.8, 2.95) on subgoal 3's stretch (the lift)
    ahead = path_ahead(sc2.path, sc2.subgoals, 3, (13.0, 3.12))
    assert ahead[0] == (13.0, 3.12)
    assert ahead[1] == (13.8, 2.95) and ahead[1:] == path[path.index((13.8, 2.95)):]
    # k = 0: the stretch from the path's first vertex; a start near the first door
    ahead0 = path_ahead(sc2.path, sc2.subgoals, 0, (7.0, 4.3))
    assert ahead0[1] == (7.55, 4.3) and ahead0[-1] == path[-1]


@pytest.mark.slow
def test_collect_demos_follower_episodes_of_the_training_resets():
    cfg = compose("train", ["train.demos.episodes=3", "world.max_steps=150",
                            "train.demos.task={train_scenario_weights:{sc2:1},train_subgoal_weights:{sc2:[0,0,0,1,0]}}"])
    dcfg = demo_env_config(cfg)
    assert dcfg.task.task.reset_mode == "train" and dcfg.task.task.handover_start_p == 0.0
    assert dict(dcfg.task.task.train_scenario_weights) == {"sc2": 1}
    data, stats = collect_demos(cfg, KEYS, 7)
    assert stats["episodes"] == 3 and 1 <= stats["kept"] <= 3 and stats["transitions"] == data.numel() > 0
    assert set(data.keys(True, True)) == {"observation", "action", ("next", "reward"), ("next", "done"),
                                          ("next", "terminated"), ("next", "observation")}
    # the follower's commands: v in [0, 0.6], |w| <= 1 (turns in place at 0.8)
    a = data["action"]
    assert a[:, 0].min() >= 0.0 and a[:, 0].max() <= 0.6 + 1e-6 and a[:, 1].abs().max() <= 1.0
    # subgoal 3 starts lie before the lift: the follower drives forward toward it
    assert float(a[:, 0].mean()) > 0.1
    # the same seed gives the same transitions (regenerated on resume)
    again, _ = collect_demos(cfg, KEYS, 7)
    assert torch.equal(again["action"], data["action"])


@pytest.mark.slow
def test_trainer_mixes_demonstrations_into_every_batch(tmp_path, tiny_cfg):
    cfg = tiny_cfg("train.resume=null", "train.demos.episodes=2", "train.demos.batch_fraction=0.25")
    tr = Trainer(cfg, tmp_path / "d")
    try:
        assert tr.demo_buffer is not None and tr.demo_buffer.batch_size == 8 and tr.buffer.batch_size == 24
        assert len(tr.demo_buffer) == tr.demo_stats["transitions"] > 0
        out = tr.run()
        assert out["step"] >= 200 and out["updates"] > 0
        seen = []
        orig = tr.loss.forward

        def spy(batch):
            seen.append(batch.shape[0])
            return orig(batch)

        tr.loss.forward = spy
        tr._update()
        assert seen == [32]
    finally:
        tr.close()
    off = Trainer(tiny_cfg("train.resume=null"), tmp_path / "o")
    try:
        assert off.demo_buffer is None and off.buffer.batch_size == 32
    finally:
        off.close()


@pytest.mark.parametrize("override, match", [
    ("train.demos.batch_fraction=1.0", r"train.demos.batch_fraction=1.0 leaves no room"),
    ("train.demos.task={no_such_option:1}", r"train.demos.task: unknown task option 'no_such_option'"),
    ("train.demos.follower={speed:1}", r"train.demos.follower: unknown PathFollower option\(s\) \['speed'\]"),
    ("algo=dqn", r"train.demos needs the continuous \(v, w\) action"),
])
def test_demo_configuration_errors(override, match, tmp_path, tiny_cfg):
    with pytest.raises(ValueError, match=match):
        Trainer(tiny_cfg("train.resume=null", "train.demos.episodes=1", override), tmp_path / "x")


def test_demos_refuse_the_procedural_arena():
    cfg = compose("train", ["world=arena", "train.demos.episodes=1", "world.max_steps=20"])
    with pytest.raises(ValueError, match=r"procedural arena without reference paths"):
        collect_demos(cfg, KEYS, 0)


def test_bc_term_trains_the_actor_toward_the_demonstrated_actions(tmp_path, tiny_cfg):
    """train.demos.bc_weight: || mu(s) - a_demo ||^2 on the demo samples, through the actor's parameters
    only; a few updates on it alone bring the deterministic actions toward the follower's."""
    from wcrl.algos import param_groups
    from wcrl.train import demo_bc_loss

    tr = Trainer(tiny_cfg("train.resume=null", "train.demos.episodes=2", "train.demos.bc_weight=1.0"), tmp_path / "bc")
    try:
        demo = tr.demo_buffer.storage.get(slice(0, len(tr.demo_buffer)))
        with torch.no_grad():
            before = float(demo_bc_loss(tr.loss, demo))
        for o in tr.optimizers.values():
            o.zero_grad(set_to_none=True)
        demo_bc_loss(tr.loss, demo).backward()
        grads = {k: any(p.grad is not None and bool(p.grad.abs().sum() > 0) for p in ps)
                 for k, ps in param_groups(tr.loss).items()}
        assert grads["actor_network_params"] and not grads["qvalue_network_params"] and not grads["log_alpha"]
        opt = torch.optim.Adam(tr.optimizers["actor_network_params"].param_groups[0]["params"], lr=3e-3)
        for _ in range(30):
            opt.zero_grad(set_to_none=True)
            demo_bc_loss(tr.loss, demo).backward()
            opt.step()
        with torch.no_grad():
            assert float(demo_bc_loss(tr.loss, demo)) < 0.5 * before
        # in the training step the term is logged and added
        tr.buffer.extend(demo[:64])
        stats = tr._update()
        assert "loss_bc" in stats and stats["loss_bc"] >= 0.0
    finally:
        tr.close()
    with pytest.raises(ValueError, match=r"train.demos.bc_weight needs train.demos.episodes > 0"):
        Trainer(tiny_cfg("train.resume=null", "train.demos.bc_weight=1.0"), tmp_path / "x")
