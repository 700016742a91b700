"""train.device and train.collector (wcrl.collection): device resolution, worker counts and seeds, the exact
update-to-data credit, the config checks, when workers fork; with worker processes (slow): the workers take
the learner's weights, forked and spawned workers collect the same warm-up, a multi-process run, and a
resume under async collection that loses and duplicates nothing;
on a GPU (skipped without CUDA): a GPU learner trains, its checkpoints hold CPU tensors and load on the
CPU, and bench_sac.py --device cuda."""
from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from wcrl import collection
from wcrl.checkpoint import load_checkpoint
from wcrl.config import compose
from wcrl.validation import ConfigError, validate

ROOT = Path(__file__).resolve().parents[1]
CUDA = pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA GPU")


def _script(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / "bench" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


# ---------------------------------------------------------------------------------------------
# units (fast)
# ---------------------------------------------------------------------------------------------
def test_defaults_keep_the_sync_cpu_loop():
    t = compose("train").train
    assert (t.device, t.collector, t.collector_workers, t.collector_start) == ("auto", "sync", None, "auto")
    assert collection.collector_workers("sync", 8, None) == 0


def test_resolve_device(monkeypatch):
    assert collection.resolve_device("cpu") == torch.device("cpu")
    assert collection.resolve_device("CPU ") == torch.device("cpu")
    for bad in ("gpu", "tpu", "mps", "cuda:x", ""):
        with pytest.raises(ValueError, match="train.device"):
            collection.resolve_device(bad)
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert collection.resolve_device("auto") == torch.device("cpu")  # a CPU machine: auto is the CPU
    assert collection.resolve_device(None) == torch.device("cpu")
    with pytest.raises(ValueError, match="no CUDA device"):
        collection.resolve_device("cuda")


@CUDA
def test_resolve_device_on_a_gpu():
    assert collection.resolve_device("auto") == torch.device("cuda", 0)
    assert collection.resolve_device("cuda") == torch.device("cuda", 0)
    n = torch.cuda.device_count()
    assert collection.resolve_device(f"cuda:{n - 1}") == torch.device("cuda", n - 1)
    with pytest.raises(ValueError, match="only"):
        collection.resolve_device(f"cuda:{n}")


def test_collector_workers(monkeypatch):
    assert collection.collector_workers("async", 8, None) == 1
    assert collection.collector_workers("multi", 8, 4) == 4
    with pytest.raises(ValueError, match="split evenly"):
        collection.collector_workers("multi", 8, 3)
    with pytest.raises(ValueError, match="train.collector"):
        collection.collector_workers("threads", 8, None)
    for cores, n_envs, want in ((2, 8, 1), (4, 8, 2), (16, 8, 8), (8, 6, 6), (6, 8, 4), (1, 8, 1)):
        monkeypatch.setattr(collection, "available_cores", lambda c=cores: c)
        assert collection.collector_workers("multi", n_envs, None) == want, (cores, n_envs)


def test_worker_seeds():
    assert collection.worker_seed(7, 0, 0) == 7  # a fresh async run sees the sync env's episodes
    seeds = {collection.worker_seed(7, s, i) for s in (0, 4000, 8000) for i in range(4)}
    assert len(seeds) == 12  # distinct per worker and per resumed session
    assert collection.worker_seed(7, 4000, 1) == collection.worker_seed(7, 4000, 1)
    assert all(0 <= s < 2 ** 32 for s in seeds)


def test_workers_fork_only_where_safe(monkeypatch):
    """A CPU learner on Linux with no other thread forks; a GPU learner, CUDA in use or a second thread spawn; the
    global start method is back to what it was after the collector is built."""
    import multiprocessing
    import threading

    linux = sys.platform.startswith("linux")
    assert collection.fork_is_safe(torch.device("cpu")) == (linux and threading.active_count() == 1
                                                             and not torch.cuda.is_initialized())
    assert not collection.fork_is_safe(torch.device("cuda"))
    monkeypatch.setattr(threading, "active_count", lambda: 2)  # e.g. a logger's thread
    assert not collection.fork_is_safe(torch.device("cpu"))
    before = multiprocessing.get_start_method(allow_none=True)
    with collection.start_method(True):
        assert multiprocessing.get_start_method() == "fork"
    with collection.start_method(False):
        assert multiprocessing.get_start_method(allow_none=True) == before
    assert multiprocessing.get_start_method(allow_none=True) == before
    assert collection.worker_torch_seed(7) != 7 and collection.worker_torch_seed(7) == collection.worker_torch_seed(7)


@pytest.mark.parametrize("utd", [0.25, 0.1475, 0.013, 1.7])
def test_update_credit_is_exact(utd):
    """After every batch: updates == floor(utd * frames learned), also across a resume (the credit is carried)."""
    credit, updates, frames = collection.UpdateCredit(utd), 0, 0
    for i in range(200):
        if i == 77:  # a resume: a new credit object from the checkpointed fraction
            credit = collection.UpdateCredit(utd, credit.credit)
        n = 20 if i % 3 else 24
        updates += credit(n)
        frames += n
        assert updates == math.floor(utd * frames + 1e-6), (i, updates, utd * frames)
        assert 0 <= credit.credit < 1


@pytest.mark.slow
def test_config_checks(tiny_cfg):
    validate("train", tiny_cfg("train.collector=async", "train.device=cpu"))
    validate("train", tiny_cfg("train.collector=multi", "train.collector_workers=2", "train.device=cuda:1"))
    for bad, key in (("train.device=gpu", "train.device"), ("train.device=cuda:x", "train.device"),
                     ("train.collector=threads", "train.collector"),
                     ("train.collector=multi train.collector_workers=3", "train.collector_workers"),
                     ("train.collector_workers=0", "train.collector_workers"),
                     ("train.collector=async train.collector_start=fork", "train.collector_start")):
        with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
            validate("train", tiny_cfg(*bad.split()))


def test_cpu_weights_are_a_cpu_view():
    net = torch.nn.Linear(3, 2)
    w = collection.cpu_weights(net)
    assert all(v.device.type == "cpu" for v in w.values(True, True))
    assert w["weight"].data_ptr() == net.weight.data_ptr()  # no copy on the CPU


# ---------------------------------------------------------------------------------------------
# worker processes (slow: each collector starts a Python process)
# ---------------------------------------------------------------------------------------------
@pytest.mark.slow
def test_async_workers_take_the_learners_weights():
    """push_weights reaches the worker's policy copy: once the learner's weights are zero, the worker's actions
    come from a zero network (loc == 0) within two batches."""
    from wcrl.algos import build_sac
    from wcrl.train import make_train_env

    cfg = compose("train", ["train.num_envs=2", "algo.model.hidden=[32,32]", "world.max_steps=60"])
    env = make_train_env(cfg, 2, 0)
    parts = build_sac(cfg.algo, env)
    col = collection.make_collector("async", env=env, make_env=make_train_env, cfg=cfg, policy=parts.policy, frames=20,
                                    total_frames=-1, init_random=0, device=torch.device("cpu"), seed=0, step=0,
                                    workers=None, threads=1)
    try:
        locs = []
        for i, data in enumerate(col):
            locs.append(float(data["loc"].abs().max()))
            if i == 1:
                with torch.no_grad():
                    for p in parts.policy.parameters():
                        p.zero_()
            collection.push_weights(col, "async", parts.policy)
            if i == 4:
                break
    finally:
        col.shutdown()
        env.close()
    assert locs[0] > 0 and locs[1] > 0
    assert locs[3] == 0 and locs[4] == 0, locs  # at most one batch behind


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="workers fork on Linux only")
def test_forked_and_spawned_workers_collect_the_same_warm_up(monkeypatch):
    """The worker seeds its env and its torch generator (the random actions) from its seed: a forked worker (the
    default on the CPU) collects the random warm-up transitions a spawned one does, however the learner's
    generator was used before."""
    from wcrl.algos import build_sac
    from wcrl.train import make_train_env

    # earlier collectors of this test session leave multiprocessing's queue and resource-sharer threads behind
    monkeypatch.setattr(collection, "fork_is_safe", lambda device: True)

    cfg = compose("train", ["train.num_envs=2", "algo.model.hidden=[32,32]", "world.max_steps=60"])
    env = make_train_env(cfg, 2, 0)
    parts = build_sac(cfg.algo, env)
    batches = {}
    try:
        for start in ("auto", "spawn"):
            torch.rand(100)  # the learner's generator moves on: a forked worker must not inherit its state
            col = collection.make_collector("async", env=env, make_env=make_train_env, cfg=cfg, policy=parts.policy,
                                            frames=20, total_frames=-1, init_random=40, device=torch.device("cpu"),
                                            seed=3, step=0, workers=None, threads=1, start=start)
            try:
                assert all(p._start_method == ("fork" if start == "auto" else "spawn") for p in col.procs)
                it = iter(col)
                batches[start] = torch.cat([next(it).reshape(-1) for _ in range(2)])  # both within the warm-up
            finally:
                col.shutdown()
    finally:
        env.close()
    for key in ("action", "observation", ("next", "observation"), ("next", "reward")):
        assert torch.equal(batches["auto"][key], batches["spawn"][key]), key


@pytest.mark.slow
def test_multi_collector_run(tmp_path, tiny_cfg):
    from wcrl.train import Trainer

    utd = 0.1475
    tr = Trainer(tiny_cfg("train.collector=multi", "train.collector_workers=2", f"train.utd_ratio={utd}",
                          "train.total_steps=200", "train.eval_every=1000", "train.resume=null"), tmp_path / "m")
    try:
        tr.run()
        assert tr.step == 200 == len(tr.buffer) == tr.collector._frames
        # worker batches of 10: learning from the batch that reaches init_random_steps=60 (frames 51..200)
        assert tr.updates == math.floor(utd * 150 + 1e-6)
    finally:
        tr.close()
    assert torch.get_num_threads() == 1


@pytest.mark.slow
def test_async_resume_loses_and_duplicates_nothing(tmp_path, tiny_cfg):
    """Run with async collection, kill right after the checkpoint at step 200 (frames the worker holds are lost with
    the process), resume: the step counter, the collector's frame counter, the buffer and the update count agree,
    the saved transitions come back first and none is duplicated."""
    from wcrl.train import Trainer

    utd, run = 0.1475, tmp_path / "run"
    overrides = ("train.collector=async", "train.save_buffer=true", "train.total_steps=400", "train.checkpoint_every=100",
                 "train.eval_every=1000", f"train.utd_ratio={utd}")

    class Killed(Exception):
        pass

    a = Trainer(tiny_cfg(*overrides), run)
    save = a.save

    def save_then_die(name="last.pt", state=None):
        save(name, state)
        if name == "last.pt" and a.step >= 200:
            raise Killed

    a.save = save_then_die
    try:
        with pytest.raises(Killed):
            a.run()
        assert not any(p.is_alive() for p in a.collector.procs)  # the worker went down with the run
    finally:
        a.close()
    ckpt_path = run / "checkpoints" / "last.pt"
    ckpt = load_checkpoint(ckpt_path)
    # batches of 20; learning from the batch ending at step 60 (init_random_steps): 160 frames learned by step 200
    assert (ckpt["step"], ckpt["collector"]) == (200, "async")
    assert ckpt["updates"] == math.floor(utd * 160) and ckpt["update_credit"] == pytest.approx(utd * 160 % 1)
    saved = load_checkpoint(run / "checkpoints" / ckpt["buffer"]["file"])
    saved = TensorDict(saved["data"], batch_size=[saved["transitions"]])
    assert saved.batch_size[0] == 200

    b = Trainer(tiny_cfg(*overrides), run)  # train.resume=auto
    try:
        assert (b.step, b.updates, len(b.buffer)) == (200, ckpt["updates"], 200)
        assert b.update_credit == pytest.approx(ckpt["update_credit"])
        b.run()
        assert b.step == 400 == len(b.buffer)
        assert b.collector._frames == 400 - 200  # the collector's counter starts at the resumed step
        assert b.updates == math.floor(utd * 360 + 1e-6)  # exact across the resume (the credit carried)
        stored = b.buffer._storage._storage[:400]
        for key in ("observation", "action", ("next", "observation")):
            assert torch.equal(stored[key][:200], saved[key]), key  # nothing lost at the seam
        rows = torch.cat([stored["observation"], stored["action"], stored["next", "observation"]], -1)
        assert torch.unique(rows, dim=0).shape[0] == 400  # nothing duplicated
    finally:
        b.close()
    # a sync run resumed from the async checkpoint draws fresh episodes (its env generators were never used)
    c = Trainer(tiny_cfg(*overrides[1:], "train.collector=sync", f"train.resume={ckpt_path}"), tmp_path / "c")
    try:
        fresh = Trainer(tiny_cfg(*overrides[1:], "train.collector=sync", "train.resume=null"), tmp_path / "f")
        try:
            assert [s.rng.bit_generator.state for s in c.env.base_env.sims] != \
                [s.rng.bit_generator.state for s in fresh.env.base_env.sims]
        finally:
            fresh.close()
    finally:
        c.close()


# ---------------------------------------------------------------------------------------------
# GPU (skipped without CUDA, run whenever one is present)
# ---------------------------------------------------------------------------------------------
@CUDA
def test_bench_sac_update_on_the_gpu():
    from wcrl.losses.fast_sac import FastSACLoss

    run, loss = _script("bench_sac").make_wcrl(FastSACLoss, 512, 0, device="cuda")
    assert all(p.device.type == "cuda" for p in loss.parameters())
    before = [p.detach().clone() for p in loss.actor_network_params.values(True, True)]
    run(2)
    assert any(not torch.equal(a, b) for a, b in zip(loss.actor_network_params.values(True, True), before))


@CUDA
@pytest.mark.slow
@pytest.mark.parametrize("mode", ["sync", "async"])
def test_gpu_learner_trains_and_its_checkpoints_load_on_the_cpu(mode, tmp_path, tiny_cfg):
    from wcrl.evaluate import load_policy
    from wcrl.train import Trainer, evaluate_policy

    run = tmp_path / mode
    tr = Trainer(tiny_cfg("train.device=cuda", f"train.collector={mode}", "train.resume=null"), run)
    try:
        assert tr.device.type == "cuda"
        assert all(p.device.type == "cuda" for p in tr.loss.parameters())
        assert all(p.device.type == "cuda" for p in tr.parts.policy.parameters())
        tr.run()
        assert tr.step == 200 and tr.updates > 0 and len(tr.buffer) == 200
        assert tr.buffer._storage._storage["observation"].device.type == "cuda"
    finally:
        tr.close()

    def tensors(obj):
        if isinstance(obj, torch.Tensor):
            yield obj
        elif isinstance(obj, dict):
            for v in obj.values():
                yield from tensors(v)
        elif isinstance(obj, (list, tuple)):
            for v in obj:
                yield from tensors(v)

    ckpt = load_checkpoint(run / "checkpoints" / "last.pt")
    raw = torch.load(run / "checkpoints" / "last.pt", weights_only=True)  # no map_location: as written
    assert all(t.device.type == "cpu" for t in tensors(raw))
    # the CPU resumes it (a CPU-only machine) ...
    cpu = Trainer(tiny_cfg("train.device=cpu", "train.total_steps=240", f"train.resume={run / 'checkpoints' / 'last.pt'}"),
                  tmp_path / "cpu")
    try:
        assert (cpu.step, cpu.updates) == (ckpt["step"], ckpt["updates"])
        for k, v in cpu.loss.state_dict().items():
            assert torch.equal(v, ckpt["loss"][k]), k
        cpu.run()
        assert cpu.step == 240
    finally:
        cpu.close()
    # ... and evaluates and exports it on the CPU
    env, policy, _ = load_policy(run / "checkpoints" / "best.pt")
    try:
        assert all(p.device.type == "cpu" for p in policy.parameters())
        ev = evaluate_policy(env, policy, episodes=1, seed=10_000)
        assert np.isfinite(ev["return"])
    finally:
        env.close()


@CUDA
@pytest.mark.slow
def test_bench_sac_on_the_gpu(tmp_path):
    out = _script("bench_sac").main(["--device", "cuda", "--repeats", "1", "--updates", "5", "--warmup", "2",
                                     "--buffer", "2000", "--no-uc", "--out", str(tmp_path / "sac.md")])
    assert out["updates_per_s"]["(b) wcrl + FastSACLoss"] > 0
    assert torch.cuda.get_device_name(0) in (tmp_path / "sac.md").read_text()


# ---------------------------------------------------------------------------------------------
# the end-to-end benchmark (slow: one Python process per variant)
# ---------------------------------------------------------------------------------------------
@pytest.mark.slow
def test_bench_train_smoke(tmp_path):
    bench = _script("bench_train")
    sb3 = importlib.util.find_spec("stable_baselines3") is not None
    devices = "cpu,cuda" if torch.cuda.is_available() else "cpu"
    results = bench.main(["--steps", "240", "--init-random", "80", "--buffer", "2000", "--frames", "16", "--batch", "32", "--modes",
                          "sync,async", "--devices", devices, *([] if sb3 else ["--no-sb3"]), "--out",
                          str(tmp_path / "bench.md"), "world.max_steps=60"])
    kinds = {(r["kind"], r["mode"], r["device"]) for r in results}
    assert ("wcrl", "sync", "cpu") in kinds and ("wcrl", "async", "cpu") in kinds
    assert (("sb3", "sb3", "cpu") in kinds) == sb3
    for r in results:
        assert r["steps"] >= 240 and r["updates"] > 0 and r["wall_s"] > 0
        if r["kind"] == "wcrl":
            assert r["updates"] == math.floor(0.25 * (r["steps"] - 64) + 1e-6) or r["mode"] == "sync"
    text = (tmp_path / "bench.md").read_text()
    assert "| wcrl train.collector=async | cpu |" in text and "cores" in text
