"""The training loop (wcrl.train) on tiny budgets: end-to-end runs of every algo and sensors option
(checkpoints, resume, evaluation), an exact checkpoint round trip, kill -9 and resume of the CLI,
corrupt checkpoints, the DQN action discretisation, and composing every config group option."""
from __future__ import annotations

import os
import random
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import hydra
import numpy as np
import pytest
import torch
from omegaconf import OmegaConf
from torchrl.data import Bounded, OneHot
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import check_env_specs
from torchrl.objectives import HardUpdate, SoftUpdate

from wcrl.checkpoint import CheckpointError, load_checkpoint
from wcrl.config import compose
from wcrl.envs import DiscreteActions, make_env
from wcrl.train import Trainer, evaluate_policy, make_logger, make_train_env, train

ROOT = Path(__file__).resolve().parents[1]
CONF = ROOT / "conf"

def options(group: str) -> list[str]:
    return sorted(p.stem for p in (CONF / group).glob("*.yaml"))


def _equal(a, b, path="") -> None:
    """Recursive equality of nested dicts / lists / tensors (optimizer and loss states)."""
    if isinstance(a, torch.Tensor):
        assert isinstance(b, torch.Tensor) and a.shape == b.shape and a.dtype == b.dtype, path
        assert torch.equal(a, b), path
    elif isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), (path, sorted(map(str, a)), sorted(map(str, b)))
        for k in a:
            _equal(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            _equal(x, y, f"{path}[{i}]")
    else:
        assert a == b, (path, a, b)


# ---------------------------------------------------------------------------------------------
# end to end: train, checkpoints, resume, evaluate
# ---------------------------------------------------------------------------------------------
RUNS = [("sac", "sonar"), ("sac_torchrl", "sonar"), ("dqn", "sonar"), ("sac", "no_imu"), ("sac", "history2"), ("sac", "lidar")]


@pytest.mark.slow
@pytest.mark.parametrize("algo,sensors", RUNS, ids=[f"{a}-{s}" for a, s in RUNS])
def test_train_resume_evaluate(algo, sensors, tmp_path, capsys, tiny_cfg):
    run_dir = tmp_path / "run"
    cfg = tiny_cfg(f"algo={algo}", f"sensors={sensors}")
    out1 = train(cfg, run_dir)
    assert out1["step"] == 200 and out1["updates"] > 0
    last, best = run_dir / "checkpoints" / "last.pt", run_dir / "checkpoints" / "best.pt"
    assert last.is_file() and best.is_file()
    assert (run_dir / "history.json").is_file() and (run_dir / "learning_curve.png").is_file()
    for p in (last, best):
        ckpt = torch.load(p, weights_only=True)
        assert ckpt["algo"] == algo and ckpt["step"] <= 200
    ckpt = torch.load(last, weights_only=True)
    assert ckpt["step"] == 200 and ckpt["updates"] == out1["updates"]

    # resume: a larger budget in the same run dir continues from the saved step
    capsys.readouterr()
    cfg2 = cfg.copy()
    cfg2.train.total_steps = 260
    out2 = train(cfg2, run_dir)
    printed = capsys.readouterr().out
    assert f"resumed from {last} at step 200 ({out1['updates']} updates" in printed
    assert out2["step"] == 260 and out2["updates"] > out1["updates"]
    assert torch.load(last, weights_only=True)["step"] == 260

    # evaluate the best policy (what a user does after training): on the training run's eval
    # episodes it scores what it scored when it was kept
    best_ckpt = torch.load(best, weights_only=True)
    eval_seed = int(cfg.seed) + 10_000
    env = make_train_env(cfg, None, eval_seed)
    parts = hydra.utils.get_method(cfg.algo.builder)(cfg.algo, env)
    parts.loss.load_state_dict(best_ckpt["loss"])
    ev = evaluate_policy(env, parts.eval_policy, episodes=1, seed=eval_seed)
    env.close()
    assert set(ev) == {"return", "success", "crash", "length"}
    assert np.isfinite(ev["return"]) and 1 <= ev["length"] <= 60 and 0 <= ev["success"] <= 1
    assert ev["return"] == pytest.approx(best_ckpt["best"], rel=1e-4, abs=1e-3)


# ---------------------------------------------------------------------------------------------
# exact checkpoint round trip
# ---------------------------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("algo", ["sac", "dqn"])
def test_checkpoint_round_trip(algo, tmp_path, tiny_cfg):
    cfg = tiny_cfg(f"algo={algo}", "train.total_steps=100", "train.eval_every=1000", "train.resume=null")
    a = Trainer(cfg, tmp_path / "a")
    try:
        a.run()
        assert a.updates > 0 and a.step == 100
        a.save("last.pt")
        state = load_checkpoint(tmp_path / "a" / "checkpoints" / "last.pt")  # through the file, weights_only
        # what the saved RNGs produce next
        want_torch, want_np, want_py = torch.rand(4), np.random.rand(3), random.random()
        want_env = [s.rng.bit_generator.state for s in a.env.base_env.sims]
        loss_a = {k: v.clone() for k, v in a.loss.state_dict().items()}
        opt_a = {k: o.state_dict() for k, o in a.optimizers.items()}
    finally:
        a.close()
    torch.manual_seed(999)  # scramble the global generators
    np.random.seed(999)
    random.seed(999)
    b = Trainer(cfg, tmp_path / "b")
    try:
        assert any(not torch.equal(v, loss_a[k]) for k, v in b.loss.state_dict().items() if v.is_floating_point())
        b.load_state(state)
        assert (b.step, b.updates, b.best) == (a.step, a.updates, a.best)
        sd = b.loss.state_dict()
        assert set(sd) == set(loss_a)
        assert any(k.startswith("target_") for k in sd)  # target networks are part of the state
        for k, v in loss_a.items():
            assert torch.equal(sd[k], v), k
        _equal(opt_a, {k: o.state_dict() for k, o in b.optimizers.items()}, "optimizers")
        assert b.history == a.history
        assert torch.equal(torch.rand(4), want_torch)
        assert np.array_equal(np.random.rand(3), want_np)
        assert random.random() == want_py
        assert [s.rng.bit_generator.state for s in b.env.base_env.sims] == want_env
        # training goes on from the restored state
        td = b.env.rollout(3)
        b.buffer.extend(td.reshape(-1).select(*b.loss.in_keys, strict=False))
        b._update()
        assert b.updates == a.updates + 1
    finally:
        b.close()


@pytest.mark.slow
def test_min_buffer_size_holds_updates_back_after_a_resume_without_buffer(tmp_path, tiny_cfg):
    """train.min_buffer_size: a resume that did not keep the buffer collects with the resumed policy
    before updating again (no updates on a handful of fresh transitions)."""
    cfg = tiny_cfg("train.total_steps=100", "train.eval_every=1000", "train.resume=null")
    a = Trainer(cfg, tmp_path / "a")
    try:
        a.run()
        assert a.updates > 0
    finally:
        a.close()
    last = tmp_path / "a" / "checkpoints" / "last.pt"
    for min_buffer, more_updates in ((None, True), (150, True), (500, False)):
        cfg = tiny_cfg("train.total_steps=300", "train.eval_every=1000", f"train.resume={last}",
                       f"train.min_buffer_size={'null' if min_buffer is None else min_buffer}")
        b = Trainer(cfg, tmp_path / f"b{min_buffer}")
        try:
            assert len(b.buffer) == 0 and b.updates == a.updates
            b.run()
            assert b.step == 300
            # 200 new transitions: updates from the first batch (null), from 150 on, or never (500)
            n = b.updates - a.updates
            assert (n > 0) == more_updates, (min_buffer, n)
            if min_buffer == 150:
                assert n < round(0.1 * 200)
        finally:
            b.close()


@pytest.mark.slow
def test_matmul_precision_is_set_and_checked(tmp_path, tiny_cfg):
    """train.matmul_precision sets torch's float32 matmul precision for the run; unknown values are named."""
    try:
        b = Trainer(tiny_cfg("train.matmul_precision=medium", "train.resume=null"), tmp_path / "m")
        try:
            assert torch.get_float32_matmul_precision() == "medium"
        finally:
            b.close()
        with pytest.raises(ValueError, match=r"unknown train.matmul_precision 'bf16'"):
            Trainer(tiny_cfg("train.matmul_precision=bf16", "train.resume=null"), tmp_path / "x")
        Trainer(tiny_cfg("train.resume=null"), tmp_path / "h").close()
        assert torch.get_float32_matmul_precision() == "highest"
    finally:
        torch.set_float32_matmul_precision("highest")


@pytest.mark.slow
def test_eval_scenarios_evaluate_whole_scenarios_from_their_starts(tmp_path, tiny_cfg):
    """train.eval_scenarios: the in-training evaluation runs these scenarios from their (jittered) starts,
    in turn; unknown names are a clear error."""
    tr = Trainer(tiny_cfg("train.resume=null", "train.eval_scenarios=[sc2,sc1]"), tmp_path / "e")
    try:
        task = tr.eval_env.base_env.task
        assert task.cfg.reset_mode == "eval" and task.cfg.eval_start_jitter == 0.1
        seen = []
        orig = task.reset

        def spy():
            reading = orig()
            seen.append((task.scenario.name, task.index, reading["true_pose"][:2].copy()))
            return reading

        task.reset = spy
        ev = evaluate_policy(tr.eval_env, tr.parts.eval_policy, 3, 0, tr.eval_scenarios)
        assert set(ev) == {"return", "success", "crash", "length", "success_sc1", "success_sc2", "goals_sc1", "goals_sc2"}
        assert all(0.0 <= ev[k] <= 1.0 for k in ev if k.startswith(("success", "goals")))
        names = [n for n, _, _ in seen]
        assert names[:3] == ["sc2", "sc1", "sc2"] and all(k == 0 for _, k, _ in seen)
        world = tr.eval_env.base_env.world
        for name, _, xy in seen[:3]:
            start = world.scenario(name).start
            assert abs(xy[0] - start.x) <= 0.11 and abs(xy[1] - start.y) <= 0.11
    finally:
        tr.close()
    assert tr_default_is_training_resets(tiny_cfg, tmp_path)
    with pytest.raises(ValueError, match=r"train.eval_scenarios: world 'wst_train' has no scenario 'sc9'"):
        Trainer(tiny_cfg("train.resume=null", "train.eval_scenarios=[sc9]"), tmp_path / "x")
    with pytest.raises(ValueError, match=r"train.eval_scenarios must be a list of scenario names, got 'sc1'"):
        Trainer(tiny_cfg("train.resume=null", "train.eval_scenarios=sc1"), tmp_path / "y")


def tr_default_is_training_resets(tiny_cfg, tmp_path) -> bool:
    tr = Trainer(tiny_cfg("train.resume=null"), tmp_path / "d")
    try:
        return tr.eval_scenarios is None and tr.eval_env.base_env.task.cfg.reset_mode == "train"
    finally:
        tr.close()


@pytest.mark.slow
def test_checkpoint_of_other_algo_is_refused(tmp_path, tiny_cfg):
    cfg = tiny_cfg("algo=sac", "train.resume=null")
    a = Trainer(cfg, tmp_path / "a")
    state = a.state()
    a.close()
    b = Trainer(tiny_cfg("algo=dqn", "train.resume=null"), tmp_path / "b")
    try:
        with pytest.raises(CheckpointError, match="sac"):
            b.load_state(state)
    finally:
        b.close()


# ---------------------------------------------------------------------------------------------
# kill -9 and resume of the CLI; corrupt checkpoints
# ---------------------------------------------------------------------------------------------
@pytest.mark.slow
def test_kill_9_then_resume(tmp_path, tiny_cfg, tiny_overrides):
    run_dir = tmp_path / "run"
    cmd = [sys.executable, "-m", "wcrl.train", *tiny_overrides, "train.total_steps=600", "train.checkpoint_every=100",
           "train.eval_every=300", f"hydra.run.dir={run_dir}"]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    last = run_dir / "checkpoints" / "last.pt"
    with open(tmp_path / "first.log", "w") as log:
        proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=log, stderr=subprocess.STDOUT, env=env)
        try:
            deadline = time.time() + 90
            while not last.exists() and proc.poll() is None and time.time() < deadline:
                time.sleep(0.02)
            assert last.exists(), (tmp_path / "first.log").read_text()[-3000:]
            assert proc.poll() is None, "the run finished before it could be killed"
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait(30)
        finally:
            if proc.poll() is None:  # a failed assertion above: do not leave it running
                proc.kill()
                proc.wait(30)
    assert proc.returncode == -signal.SIGKILL
    ckpt = torch.load(last, weights_only=True)
    saved = int(ckpt["step"])
    assert 0 < saved < 600
    res = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, env=env, timeout=120)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-3000:]
    assert f"resumed from {last} at step {saved} " in res.stdout
    assert '"step": 600' in res.stdout
    assert torch.load(last, weights_only=True)["step"] == 600

    # a truncated copy is refused with an error naming the file
    bad = tmp_path / "bad.pt"
    data = last.read_bytes()
    bad.write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match=re.escape(str(bad))):
        load_checkpoint(bad)
    with pytest.raises(CheckpointError, match=re.escape(str(bad))):
        train(tiny_cfg(f"train.resume={bad}"), tmp_path / "other")
    with pytest.raises(CheckpointError, match="does not exist"):
        train(tiny_cfg(f"train.resume={tmp_path / 'missing.pt'}"), tmp_path / "other")


# ---------------------------------------------------------------------------------------------
# DQN: discrete actions, epsilon schedule, the env-transforms hook
# ---------------------------------------------------------------------------------------------
@pytest.mark.slow
def test_discrete_actions_specs_and_grid():
    cfg = compose("config", ["world.max_steps=60"])
    env = TransformedEnv(make_env(cfg), DiscreteActions())
    check_env_specs(env, seed=0)
    assert isinstance(env.action_spec, OneHot) and env.action_spec.shape == (15,)
    assert isinstance(env.base_env.action_spec, Bounded) and env.base_env.action_spec.shape == (2,)
    t = env.transform[-1]
    grid = t.to_continuous(torch.eye(15, dtype=torch.long))
    want = torch.tensor([[v, w] for v in (0.0, 0.5, 1.0) for w in (-1.0, -0.5, 0.0, 0.5, 1.0)])
    assert torch.equal(grid, want)
    with pytest.raises(ValueError, match="no entry set"):
        t.to_continuous(torch.zeros(15, dtype=torch.long))
    env.close()

    envb = TransformedEnv(make_env(cfg, num_envs=3), DiscreteActions(n_linear=2, n_angular=3))
    check_env_specs(envb, seed=0)
    assert envb.action_spec.shape == (3, 6)
    seen = []
    base_step = envb.base_env._step
    envb.base_env._step = lambda td: (seen.append(td["action"].clone()), base_step(td))[1]
    td = envb.reset()
    td["action"] = torch.nn.functional.one_hot(torch.tensor([0, 4, 5]), 6)
    out = envb.step(td)
    assert torch.equal(seen[0], torch.tensor([[0.0, -1.0], [1.0, 0.0], [1.0, 1.0]]))
    assert out["action"].shape == (3, 6)  # the rollout keeps the discrete action
    envb.close()


@pytest.mark.slow
def test_make_train_env_applies_algo_env_transforms():
    sac = compose("train", ["algo=sac"])
    assert OmegaConf.select(sac, "algo.env_transforms") is None  # missing means none
    env = make_train_env(sac, 2, 0)
    assert isinstance(env.action_spec, Bounded) and env.action_spec.shape == (2, 2)
    env.close()
    dqn = compose("train", ["algo=dqn"])
    for n in (2, None):
        env = make_train_env(dqn, n, 0)
        assert isinstance(env.action_spec, OneHot) and env.action_spec.shape[-1] == 15
        check_env_specs(env, seed=0)
        env.close()


@pytest.mark.slow
def test_dqn_parts_and_epsilon_schedule():
    cfg = compose("train", ["algo=dqn", "algo.exploration.annealing_steps=1000", "algo.exploration.eps_end=0.1"])
    env = make_train_env(cfg, 2, 0)
    parts = hydra.utils.get_method(cfg.algo.builder)(cfg.algo, env)
    loss = parts.loss
    assert loss.double_dqn and loss.delay_value
    assert set(k for k, _ in loss.named_parameters()) and all(k.startswith("value_network_params") for k, _ in loss.named_parameters())
    egreedy = parts.policy[-1]
    parts.on_collect(0)
    assert float(egreedy.eps) == pytest.approx(1.0)
    parts.on_collect(500)
    assert float(egreedy.eps) == pytest.approx(0.55)
    parts.on_collect(5000)
    assert float(egreedy.eps) == pytest.approx(0.1)
    # greedy eval policy and the exploring policy on a batched env
    td = env.reset()
    parts.on_collect(10**9)
    out = parts.policy(td.clone())
    assert out["action"].shape == (2, 15) and (out["action"].sum(-1) == 1).all()
    assert isinstance(parts.target_updater, SoftUpdate)
    # the target updater is a config choice
    hard = compose("train", ["algo=dqn", "algo.target_update._target_=torchrl.objectives.HardUpdate",
                             "~algo.target_update.tau", "+algo.target_update.value_network_update_interval=10"])
    parts = hydra.utils.get_method(hard.algo.builder)(hard.algo, env)
    assert isinstance(parts.target_updater, HardUpdate)
    env.close()


# ---------------------------------------------------------------------------------------------
# config composition: every option of every group
# ---------------------------------------------------------------------------------------------
EXPECTED = {
    "world": {"arena", "real_circuit", "wst_train", "wst_unseen"},
    "sensors": {"sonar", "no_imu", "history2", "lidar"},
    "algo": {"sac", "dqn"},
    "randomization": {"none", "sim2real"},
    "task": {"autonomous", "shared_control"},
    "logger": {"csv", "wandb", "tensorboard"},
}
CASES = [(g, o) for g in EXPECTED for o in options(g)]


def test_every_expected_option_exists():
    for group, want in EXPECTED.items():
        assert want <= set(options(group)), group


#: the option of the quick subset (it builds the algo's parts too); the others are ``slow``
FAST_OPTION = ("algo", "sac")


@pytest.mark.parametrize("group,option", [c if c == FAST_OPTION else pytest.param(*c, marks=pytest.mark.slow)
                                          for c in CASES if c[0] != "logger"],
                         ids=[f"{g}={o}" for g, o in CASES if g != "logger"])
def test_compose_group_option(group, option, tmp_path):
    cfg = compose("train", [f"{group}={option}", "train.num_envs=2"])
    OmegaConf.to_container(cfg, resolve=True)  # every interpolation resolves
    if group == "world":
        assert cfg.world.name == option
    if group == "algo":
        assert cfg.algo.name == option
    env = make_train_env(cfg, 2, 0)
    try:
        td = env.reset()
        assert td["observation"].shape[0] == 2
        if group == "algo":  # the builder works on its env
            parts = hydra.utils.get_method(cfg.algo.builder)(cfg.algo, env)
            assert parts.eval_policy(td.clone())["action"].shape[:1] == (2,)
        else:
            env.rollout(3, break_when_any_done=False)
    finally:
        env.close()


@pytest.mark.parametrize("option", [o if o == "csv" else pytest.param(o, marks=pytest.mark.slow) for o in options("logger")])
def test_make_logger(option, tmp_path, monkeypatch):
    monkeypatch.setenv("WANDB_MODE", "offline")
    monkeypatch.setenv("WANDB_DIR", str(tmp_path / "wandb"))
    monkeypatch.setenv("WANDB_SILENT", "true")
    monkeypatch.setenv("WANDB_CONFIG_DIR", str(tmp_path / "wandb_config"))
    monkeypatch.setenv("WANDB_CACHE_DIR", str(tmp_path / "wandb_cache"))
    monkeypatch.delenv("WANDB_API_KEY", raising=False)
    (tmp_path / "wandb").mkdir()
    cfg = compose("train", [f"logger={option}"])
    hydra.utils.get_class(cfg.logger._target_)
    if option == "tensorboard":
        pytest.importorskip("tensorboard", reason="tensorboard is not installed (not a declared dependency)")
    logger = make_logger(cfg, tmp_path / "logs")
    try:
        logger.log_scalar("train/x", 1.0, step=1)
    finally:
        if option == "wandb":
            logger.experiment.finish()
    files = [p for p in tmp_path.rglob("*") if p.is_file()]
    assert files, f"logger {option} wrote nothing under {tmp_path}"


@pytest.mark.slow
def test_keep_every_and_best_metric(tmp_path, capsys, tiny_cfg):
    """train.keep_every keeps step_<N>.pt snapshots; train.best_metric picks best.pt lexicographically over
    evaluation figures; a resume that changes it starts the choice anew; bad names are a clear error."""
    run = tmp_path / "k"
    cfg = tiny_cfg("train.total_steps=200", "train.eval_every=50", "train.keep_every=100", "train.eval_episodes=2",
                   "train.eval_scenarios=[sc1,sc2]", "train.best_metric=[goals_sc2,return]")
    out = train(cfg, run)
    ck = run / "checkpoints"
    assert sorted(p.name for p in ck.glob("step_*.pt")) == ["step_100.pt", "step_200.pt"]
    assert torch.load(ck / "step_100.pt", weights_only=True)["step"] == 100
    best = torch.load(ck / "best.pt", weights_only=True)
    assert best["best_metric"] == ["goals_sc2", "return"] == out["best_metric"]
    hist = torch.load(ck / "last.pt", weights_only=True)["history"]["eval"]  # [step, return, success, crash]
    assert len(hist) == 4 and best["best"] in [h[1] for h in hist]
    assert out["best_score"][1] == pytest.approx(best["best"]) and best["best_score"] == out["best_score"]
    # resumed with another metric: the old choice is dropped and best.pt is rewritten at the next evaluation
    capsys.readouterr()
    out2 = train(tiny_cfg("train.total_steps=260", "train.eval_every=50", "train.keep_every=100", "train.eval_episodes=2",
                          "train.eval_scenarios=[sc1,sc2]", "train.best_metric=success"), run)
    assert "train.best_metric changed from ['goals_sc2', 'return'] to ['success']" in capsys.readouterr().out
    best2 = torch.load(ck / "best.pt", weights_only=True)
    assert best2["best_metric"] == ["success"] and best2["step"] == 260 and out2["best_metric"] == ["success"]
    for bad, msg in [("train.best_metric=goals_sc2", r"need train.eval_scenarios"),
                     ("train.best_metric=[return,speed]", r"train.best_metric must be one of \['return', 'success', 'success_worlds'\]"),
                     ("train.best_metric=goals_sc2 train.eval_scenarios=[sc1,sc2]",
                      r"train.eval_episodes=1 never runs that scenario")]:
        with pytest.raises(ValueError, match=msg):
            Trainer(tiny_cfg("train.resume=null", *bad.split()), tmp_path / "bad")
    with pytest.raises(ValueError, match="train.keep_every must be a positive"):
        Trainer(tiny_cfg("train.resume=null", "train.keep_every=-5"), tmp_path / "bad2")


def test_resume_drops_log_rows_logged_after_the_checkpoint(tmp_path):
    """A kill between an evaluation and its checkpoint left that evaluation's rows in the CSV logs; the
    resumed run logs it again. ``trim_csv_logs`` (called on resume) keeps the rows up to the resumed step."""
    from wcrl.train import trim_csv_logs

    ev = tmp_path / "logs" / "sac_seed0" / "scalars" / "eval"
    (ev / "procedural").mkdir(parents=True)
    (ev / "success_sc1.csv").write_text("25000,1.0\n50000,0.0\n75000,0.5\n")
    (ev / "procedural" / "success.csv").write_text("25000,0.0\n50000,0.25\n")
    untouched = ev / "crash.csv"
    untouched.write_text("25000,0.0\n")
    assert trim_csv_logs(tmp_path / "logs", 50000) == 1
    assert (ev / "success_sc1.csv").read_text() == "25000,1.0\n50000,0.0\n"
    assert (ev / "procedural" / "success.csv").read_text() == "25000,0.0\n50000,0.25\n"
    assert trim_csv_logs(tmp_path / "logs", 25000) == 2 and untouched.read_text() == "25000,0.0\n"
    assert not list(ev.rglob("*.tmp"))


def test_the_in_training_procedural_evaluation_draws_a_building_per_episode():
    """With the training's regenerate_every (20) the evaluation's few episodes saw one or two buildings."""
    from wcrl.config import compose
    from wcrl.train import world_eval_config

    cfg = compose("train", ["+experiment=generalist"])
    assert cfg.world.get("generator") is None or cfg.world.generator.regenerate_every != 1
    out = world_eval_config(cfg, "procedural")
    assert out.world.name == "procedural" and out.world.generator.regenerate_every == 1
    assert out.task.reset_mode == "train"
    assert world_eval_config(cfg, "wst_train").world.get("generator") is None
