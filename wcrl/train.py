"""Generic off-policy training (Sec. 3.4.2, 3.5.1): ``python -m wcrl.train algo=sac``.

TorchRL parts only: a ``Collector`` over the (natively batched) wheelchair env, a ``ReplayBuffer``
on ``LazyTensorStorage``, the loss named by the ``algo`` group (instantiated by Hydra), one Adam
per parameter group of the loss, the algo's target updater. Every ``train.eval_every`` env steps
the deterministic policy runs ``train.eval_episodes`` episodes in a separate env (the same
episodes each time: the eval env is reseeded) and the best checkpoint is kept (Sec. 3.5.1): best
by eval return unless ``train.best_metric`` names another evaluation figure.

Outputs, in the Hydra run directory: ``checkpoints/last.pt`` (every ``train.checkpoint_every``
steps, atomic), ``checkpoints/best.pt``, with ``train.keep_every`` also ``checkpoints/step_<N>.pt``
(kept), optionally ``checkpoints/buffer/`` (the replay buffer),
the logger's files (CSV by default), ``history.json`` and ``learning_curve.png``.

Resume: ``train.resume=auto`` (default) continues from ``checkpoints/last.pt`` of the run
directory when there is one (relaunch with ``hydra.run.dir=<that dir>``), ``train.resume=<path>``
from a given checkpoint. Restored: step and update counters, networks, target networks, the
temperature, optimizer states, RNG states, episode statistics and, with ``train.save_buffer``, the
replay buffer. Episodes in flight at the kill restart from a reset.
"""
from __future__ import annotations

import copy
import json
import math
import random
import time
from pathlib import Path

import hydra
import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf, open_dict
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.envs.utils import ExplorationType, set_exploration_type  # noqa: F401

from .algos import AlgoParts, gradient_step, param_groups
from .checkpoint import (FORMAT as CHECKPOINT_FORMAT, CheckpointError, clean_temp_files, load_buffer, load_checkpoint,
                         load_module_state, remove_stale_buffers, rng_state, save_buffer, save_checkpoint, set_rng_state)
from .config import CONFIG_PATH, register_resolvers
from .envs.factory import make_train_env  # noqa: F401  (re-export: the env factory owns it)
from .safe_config import get_builder, get_class as safe_get_class, instantiate as safe_instantiate

register_resolvers()

FORMAT = CHECKPOINT_FORMAT  # sealed checkpoints (wcrl.checkpoint: SHA-256 of the payload)


def seeded_transforms(env) -> list:
    """The env's transforms that own a ``torch.Generator`` (simulated users: wcrl.envs.users)."""
    from wcrl.envs.shared_control import _transforms

    return [t for t in _transforms(env.transform) if isinstance(getattr(t, "generator", None), torch.Generator)]


def evaluate_policy(env, policy, episodes: int, seed: int, scenarios: list[str] | None = None) -> dict[str, float]:
    """Mean return, success (all subgoals reached, no crash) and crash rate of ``episodes``
    deterministic runs (:func:`wcrl.eval.run_episodes`, :func:`wcrl.eval.episode_metrics`).

    ``scenarios``: run these whole scenarios from their starts, in turn (episode i runs
    ``scenarios[i % len]``; the env must reset in ``eval`` mode); None: whatever the env's resets give."""
    from .eval import episode_metrics, run_episodes

    env.set_seed(seed)
    base = env.base_env
    pick = (lambda i: base.set_scenario(scenarios[i % len(scenarios)])) if scenarios else None
    eps = run_episodes(env, policy, episodes, max_steps=base.task.max_steps, before_episode=pick,
                       exploration=ExplorationType.DETERMINISTIC)
    dt = base.sim.physics.control_period
    ms = [episode_metrics(ep, dt, base.task.max_steps, precision="float32") for ep in eps]
    out = {"return": float(np.mean([m["reward"] for m in ms])), "success": float(np.mean([float(m["full_success"]) for m in ms])),
           "crash": float(np.mean([float(m["crash"]) for m in ms])), "length": float(np.mean([m["steps"] for m in ms]))}
    per_scenario: dict[str, list[tuple[float, float]]] = {}
    for i, m in enumerate(ms):
        if scenarios:
            per_scenario.setdefault(scenarios[i % len(scenarios)], []).append(
                (float(m["full_success"]), min(m["goals_reached"], m["n_goals"]) / m["n_goals"]))
    for name, rows in per_scenario.items():  # with scenarios: full and goal success of each
        out[f"success_{name}"] = float(np.mean([r[0] for r in rows]))
        out[f"goals_{name}"] = float(np.mean([r[1] for r in rows]))
    return out


def best_metric_names(spec, scenarios: list[str] | None, episodes: int | None = None, extra_worlds: list[str] | None = None) -> list[str]:
    """``train.best_metric`` as a list of :func:`evaluate_policy` keys, compared in order (ties on the
    first go to the next): ``return`` (default, Sec. 3.5.1), ``success``, and with
    ``train.eval_scenarios`` ``success_<scenario>`` / ``goals_<scenario>``; with ``train.worlds``,
    ``<world>/return|success|crash`` of the other training worlds' evaluations and ``success_worlds``
    (the mean success over the main evaluation and those)."""
    names = [spec] if isinstance(spec, str) else list(spec or [])
    allowed = ["return", "success"] + [f"{k}_{n}" for n in (scenarios or []) for k in ("success", "goals")]
    allowed += ["success_worlds"] + [f"{w}/{k}" for w in (extra_worlds or []) for k in ("return", "success", "crash")]
    if not names or any(not isinstance(n, str) or n not in allowed for n in names):
        raise ValueError(f"train.best_metric must be one of {allowed} or a list of them, got {spec!r}"
                         + ("" if scenarios else " (success_<scenario> / goals_<scenario> need train.eval_scenarios)"))
    if scenarios and episodes is not None:  # per-scenario names are <success|goals>_<scenario>
        run = set(scenarios[:episodes])
        unseen = [n for n in names if "_" in n and "/" not in n and n != "success_worlds" and n.split("_", 1)[1] not in run]
        if unseen:
            raise ValueError(f"train.best_metric {unseen}: train.eval_episodes={episodes} never runs that scenario "
                             f"(episode i runs train.eval_scenarios[i % {len(scenarios)}])")
    return names


def eval_env_config(cfg: DictConfig) -> DictConfig:
    """The config of the in-training evaluation env: ``cfg`` itself, or, with ``train.eval_scenarios``,
    resets from the scenario starts (``task.reset_mode=eval``) with ``train.eval_start_jitter`` /
    ``train.eval_yaw_jitter_deg`` (the tables' 0.1 m / 5 deg by default) so that the episodes differ."""
    names = OmegaConf.select(cfg, "train.eval_scenarios", default=None)
    if not names:
        return cfg
    if isinstance(names, str) or not all(isinstance(n, str) for n in names):
        raise ValueError(f"train.eval_scenarios must be a list of scenario names, got {names!r}")
    out = copy.deepcopy(cfg)
    with open_dict(out):
        out.task.reset_mode = "eval"
        out.task.eval_start_jitter = float(cfg.train.eval_start_jitter)  # conf/train/default.yaml: 0.1 m
        out.task.eval_yaw_jitter_deg = float(cfg.train.eval_yaw_jitter_deg)  # 5 deg
    return out


def world_eval_config(cfg: DictConfig, world: str) -> DictConfig:
    """The in-training evaluation config for ``world``, one of ``train.worlds`` other than
    ``cfg.world``: its training resets (a generated building's episodes for ``procedural``, each in a new
    building: with the training's ``regenerate_every`` an evaluation saw one or two buildings, and which ones
    were drawn decided its score; docs/decisions.md "Stuck ends the episode")."""
    out = OmegaConf.create(OmegaConf.to_container(cfg, resolve=True))
    if world == "procedural":
        from wcrl.envs.factory import _generator_config

        generator = {**_generator_config(cfg).to_dict(), "regenerate_every": 1}
        out.world = {"name": "procedural", "file": None, "max_steps": None, "generator": generator}
    else:
        out.world = {"name": world, "file": None, "max_steps": None}
    out.task.reset_mode = "train"
    return out


def trim_csv_logs(log_dir: Path, step: int) -> int:
    """Drop the rows after env step ``step`` from the CSV logger's scalar files under ``log_dir``
    (``<exp>/scalars/**/<name>.csv``, rows ``step,value``), each file rewritten atomically; returns the
    rows dropped. A run resumed from its ``last.pt`` at ``step`` then logs every later step once: a kill
    between an evaluation and its checkpoint used to leave that evaluation in the files twice."""
    dropped = 0
    for f in sorted(Path(log_dir).glob("*/scalars/**/*.csv")):
        lines = f.read_text().splitlines(keepends=True)
        kept = [ln for ln in lines if not ln.strip() or not ln.split(",", 1)[0].strip().isdigit()
                or int(ln.split(",", 1)[0]) <= step]
        if len(kept) != len(lines):
            dropped += len(lines) - len(kept)
            tmp = f.with_name(f.name + ".tmp")
            tmp.write_text("".join(kept))
            tmp.replace(f)
    return dropped


def make_logger(cfg: DictConfig, log_dir: Path):
    """The TorchRL logger of ``cfg.logger`` (csv, wandb offline, tensorboard) writing under ``log_dir``."""
    import inspect

    try:
        target = safe_get_class(cfg.logger._target_, "logger._target_")
        if "Tensorboard" in cfg.logger._target_:
            import tensorboard  # noqa: F401  (TorchRL imports it lazily; fail early with a clear message)
    except ImportError as exc:
        raise ImportError(f"logger={cfg.logger._target_.split('.')[-1]} needs an extra package: {exc} "
                          "(pip install 'wcrl[tensorboard]' for TensorBoard)") from exc
    params = inspect.signature(target.__init__).parameters
    key = "log_dir" if "log_dir" in params else "save_dir"
    return safe_instantiate(cfg.logger, where="logger", exp_name=f"{cfg.algo.name}_seed{cfg.seed}", **{key: str(log_dir)})


# torch.set_float32_matmul_precision: highest = fp32 matmuls (PyTorch's default); medium lets the CPU
# (oneDNN on AMX / AVX-512 BF16) or GPU multiply in bf16 with fp32 accumulation (scripts/bench/bench_sac.py)
MATMUL_PRECISIONS = ("highest", "high", "medium")


class Trainer:
    """State of one training run; :meth:`run` trains to ``train.total_steps``."""

    def __init__(self, cfg: DictConfig, run_dir: Path):
        self.cfg, self.run_dir = cfg, Path(run_dir)
        t = cfg.train
        torch.set_num_threads(int(t.torch_threads))
        precision = str(t.get("matmul_precision", "highest"))
        if precision not in MATMUL_PRECISIONS:
            raise ValueError(f"unknown train.matmul_precision {precision!r}; expected one of {MATMUL_PRECISIONS}")
        torch.set_float32_matmul_precision(precision)
        from .collection import collector_workers, resolve_device

        # train.device: where the networks, optimizers and replay storage live; train.collector: how the
        # env is stepped (wcrl.collection); both checked before anything is built
        self.device = resolve_device(t.get("device", "auto"))
        self.collector_mode = str(t.get("collector", "sync"))
        collector_workers(self.collector_mode, int(t.num_envs), t.get("collector_workers"))
        self.update_credit = 0.0  # async / multi: the fraction of an update carried to the next batch
        seed = int(cfg.seed)
        torch.manual_seed(seed)
        np.random.seed(seed)
        random.seed(seed)
        eval_cfg = eval_env_config(cfg)  # checks train.eval_scenarios before any env exists
        self.eval_scenarios = list(t.get("eval_scenarios") or []) or None
        mix = OmegaConf.select(cfg, "train.worlds", default=None)
        self.worlds = OmegaConf.to_container(mix, resolve=True) if isinstance(mix, DictConfig) else mix
        self.extra_worlds = [w for w in (self.worlds or {}) if w != cfg.world.name]
        self.best_metric = best_metric_names(t.get("best_metric", "return"), self.eval_scenarios, int(t.eval_episodes),
                                             self.extra_worlds)
        self.keep_every = int(t.get("keep_every") or 0)
        if self.keep_every < 0:
            raise ValueError(f"train.keep_every must be a positive number of env steps or null, got {self.keep_every}")
        self.env = make_train_env(cfg, int(t.num_envs), seed, worlds=self.worlds)
        self.eval_env = make_train_env(eval_cfg, None, seed + 10_000)
        # the other training worlds of train.worlds, evaluated on their own training resets
        self.extra_eval_envs = {w: make_train_env(world_eval_config(cfg, w), None, seed + 10_000) for w in self.extra_worlds}
        if self.eval_scenarios:
            world = self.eval_env.base_env.world
            if world.procedural is not None:
                self.close()
                raise ValueError(f"train.eval_scenarios: world {world.name!r} is a procedural arena without scenarios")
            for name in self.eval_scenarios:
                try:
                    world.scenario(name)
                except KeyError as exc:
                    self.close()
                    raise ValueError(f"train.eval_scenarios: {exc.args[0]}") from None
        try:
            builder = get_builder(cfg.algo.builder)  # a registered name, never an arbitrary import
        except ValueError:
            self.close()
            raise
        self.parts: AlgoParts = builder(cfg.algo, self.env)
        self.loss = self.parts.loss
        if self.device.type != "cpu":  # built on the CPU (same initial weights), then moved, before the optimizers
            self.loss.to(self.device)
            for module in (self.parts.policy, self.parts.eval_policy):  # parts outside the loss (DQN's epsilon)
                module.to(self.device)
        self._eval_mirror = None  # the CPU copy of the evaluation policy (a GPU learner)
        self.collector = None  # the TorchRL collector of the last run() (shut down when it returns)
        lr = cfg.algo.lr
        self.optimizers = {
            name: torch.optim.Adam(params, lr=float(lr[name] if isinstance(lr, DictConfig) else lr), fused=bool(t.get("fused_optimizer", False)))
            for name, params in param_groups(self.loss).items()
        }
        self.buffer = ReplayBuffer(storage=LazyTensorStorage(int(t.buffer_size), device=self.device), batch_size=int(t.batch_size))
        self.step = 0
        self.updates = 0
        self.best = -math.inf  # the eval return of best.pt
        self.best_score: tuple[float, ...] = (-math.inf,) * len(self.best_metric)
        self.history: dict[str, list] = {"train": [], "eval": []}
        self.ckpt_dir = self.run_dir / "checkpoints"
        self._maybe_resume()
        if self.step:  # resumed: rows a killed run logged after its last checkpoint would be logged again
            trim_csv_logs(self.run_dir / "logs", self.step)
        self.logger = make_logger(cfg, self.run_dir / "logs")

    # ------------------------------------------------------------------ checkpoints
    def state(self) -> dict:
        out = {
            "format": FORMAT,
            "step": self.step,
            "updates": self.updates,
            "best": self.best,
            "best_metric": list(self.best_metric),
            "best_score": list(self.best_score),
            "loss": self.loss.state_dict(),
            "optimizers": {k: o.state_dict() for k, o in self.optimizers.items()},
            "rng": rng_state(),
            "env_rng": [s.rng.bit_generator.state for s in self.env.base_env.sims],
            "transform_rng": [t.generator.get_state() for t in seeded_transforms(self.env)],
            "history": self.history,
            "updater_counter": int(getattr(self.parts.target_updater, "counter", 0)),
            "algo": self.cfg.algo.name,
            "config": OmegaConf.to_yaml(self.cfg),
            # wcrl.collection: async / multi keep the env generators in their workers (env_rng is then the
            # unused training-process env's) and carry a fraction of an update between batches
            "collector": self.collector_mode,
            "update_credit": float(self.update_credit),
        }
        if self.device.type != "cpu":  # checkpoints hold CPU tensors whatever the device
            from torch.utils._pytree import tree_map

            out = tree_map(lambda v: v.detach().cpu() if isinstance(v, torch.Tensor) else v, out)
            out["cuda_rng"] = torch.cuda.get_rng_state(self.device)
        return out

    RESUME_KEYS = ("step", "updates", "best", "loss", "optimizers", "rng", "env_rng", "history", "algo")

    def load_state(self, ckpt: dict, path: str | Path = "<checkpoint>") -> None:
        if ckpt.get("format") != FORMAT:
            raise CheckpointError(f"checkpoint format {ckpt.get('format')} is not {FORMAT}")
        from .checkpoint import require

        require(ckpt, path, self.RESUME_KEYS)
        if ckpt.get("algo") != self.cfg.algo.name:
            raise CheckpointError(f"checkpoint is for algo {ckpt.get('algo')!r}, this run is {self.cfg.algo.name!r}")
        load_module_state(self.loss, ckpt["loss"], path)  # names and shapes checked: a CheckpointError naming them
        if not isinstance(ckpt["optimizers"], dict) or set(ckpt["optimizers"]) != set(self.optimizers):
            raise CheckpointError(f"checkpoint optimizers {sorted(ckpt['optimizers']) if isinstance(ckpt['optimizers'], dict) else ckpt['optimizers']!r} "
                                  f"do not match {sorted(self.optimizers)}")
        for k, o in self.optimizers.items():
            try:
                o.load_state_dict(ckpt["optimizers"][k])
            except (ValueError, KeyError, TypeError, RuntimeError) as exc:
                raise CheckpointError(f"checkpoint optimizer {k!r} does not fit this run: {' '.join(str(exc).split())}") from None
        self.step, self.updates, self.best = int(ckpt["step"]), int(ckpt["updates"]), float(ckpt["best"])
        saved_metric = list(ckpt.get("best_metric", ["return"]))
        if saved_metric == list(self.best_metric):
            self.best_score = tuple(float(v) for v in ckpt.get("best_score", [self.best]))
        else:  # a resumed run that changed train.best_metric: best.pt is chosen anew from the next evaluation
            print(f"train.best_metric changed from {saved_metric} to {list(self.best_metric)}: "
                  "checkpoints/best.pt is replaced at the next evaluation")
            self.best = -math.inf
        self.history = ckpt["history"]
        if "updater_counter" in ckpt and hasattr(self.parts.target_updater, "counter"):
            self.parts.target_updater.counter = int(ckpt["updater_counter"])  # HardUpdate's interval phase
        set_rng_state(ckpt["rng"])
        self.update_credit = float(ckpt.get("update_credit", 0.0))
        if self.device.type == "cuda" and isinstance(ckpt.get("cuda_rng"), torch.Tensor):
            torch.cuda.set_rng_state(ckpt["cuda_rng"], self.device)
        if ckpt.get("collector", "sync") != "sync":
            # the env generators lived in the collector's workers: this session's env starts from a seed of its own
            from .collection import worker_seed

            self.env.set_seed(worker_seed(int(self.cfg.seed), self.step, 0))
            return
        for sim, st in zip(self.env.base_env.sims, ckpt["env_rng"]):
            sim.rng.bit_generator.state = st
        for t, st in zip(seeded_transforms(self.env), ckpt.get("transform_rng", [])):
            t.generator.set_state(st)  # the simulated user's draws continue where they stopped

    def save(self, name: str = "last.pt", state: dict | None = None) -> None:
        state = self.state() if state is None else dict(state)
        ref = None
        if name == "last.pt" and self.cfg.train.save_buffer and len(self.buffer):
            # the buffer first (a sealed tensor file, no pickle), then last.pt naming it, then the older
            # buffers: a kill at any point leaves last.pt with the buffer that was saved with it
            ref = save_buffer(self.buffer, self.ckpt_dir, self.step)
        if name == "last.pt":
            state["buffer"] = ref
        save_checkpoint(state, self.ckpt_dir / name)
        if name == "last.pt" and ref is not None:
            remove_stale_buffers(self.ckpt_dir, ref["file"])

    def _maybe_resume(self) -> None:
        removed = clean_temp_files(self.ckpt_dir)  # what a kill during a save left behind
        if removed:
            print(f"removed {len(removed)} orphan temporary file(s) from {self.ckpt_dir}: {sorted(p.name for p in removed)}")
        spec = self.cfg.train.resume
        if not spec:
            return
        path = self.ckpt_dir / "last.pt" if spec == "auto" else Path(spec)
        if spec == "auto" and not path.exists():
            return
        try:
            ckpt = load_checkpoint(path)
            self.load_state(ckpt, path)
            note = load_buffer(self.buffer, ckpt, path) if self.cfg.train.save_buffer else None
        except CheckpointError as exc:
            self.close()
            raise CheckpointError(str(exc) if str(path) in str(exc) else f"{path}: {exc}") from None
        if note:
            print(note)
        print(f"resumed from {path} at step {self.step} ({self.updates} updates, buffer {len(self.buffer)})")

    # ------------------------------------------------------------------ training
    def _update(self) -> dict[str, torch.Tensor]:
        out = gradient_step(self.loss, self.optimizers, self.parts.target_updater, self.buffer.sample(),
                            self.cfg.train.grad_clip)
        self.updates += 1
        return out

    def _eval_policy(self):
        """The evaluation policy, on the CPU with the simulator: the learner's own on a CPU run, else a CPU
        mirror refreshed from it."""
        if self.device.type == "cpu":
            return self.parts.eval_policy
        from tensordict import TensorDict

        if self._eval_mirror is None:
            self._eval_mirror = copy.deepcopy(self.parts.eval_policy).to("cpu")
        TensorDict.from_module(self._eval_mirror).data.update_(TensorDict.from_module(self.parts.eval_policy).data)
        return self._eval_mirror

    def run(self) -> dict:
        t = self.cfg.train
        total = int(t.total_steps)
        remaining = total - self.step
        if remaining <= 0:
            print(f"nothing to do: step {self.step} >= total_steps {total}")
            return self.summary()
        n_envs = int(t.num_envs)
        frames = int(t.frames_per_batch)
        frames = max(n_envs, frames - frames % n_envs)
        init_random = max(0, int(t.init_random_steps) - self.step)
        min_buffer = max(int(t.batch_size), int(t.get("min_buffer_size") or 0))
        from .collection import UpdateCredit, make_collector

        mode = self.collector_mode
        # sync: Collector(self.env, policy) in this process, as always; async / multi: worker processes with
        # envs of their own, seeded from (seed, this session's first step) (wcrl.collection)
        collector = make_collector(mode, env=self.env, make_env=make_train_env, cfg=self.cfg, policy=self.parts.policy,
                                   frames=frames, total_frames=remaining + frames, init_random=init_random,
                                   device=self.device, seed=int(self.cfg.seed), step=self.step,
                                   workers=t.get("collector_workers"), threads=int(t.torch_threads), worlds=self.worlds,
                                   start=str(t.get("collector_start") or "auto"))
        self.collector = collector
        credit = UpdateCredit(float(t.utd_ratio), self.update_credit) if mode != "sync" else None
        try:
            return self._run(collector, credit, total, min_buffer)
        finally:
            collector.shutdown()
            torch.set_num_threads(int(t.torch_threads))  # TorchRL's multi-process shutdown resets the thread count

    def _run(self, collector, credit, total: int, min_buffer: int) -> dict:
        from tqdm import tqdm

        from .collection import push_weights

        t = self.cfg.train
        bar = tqdm(total=total, initial=self.step, unit="step", dynamic_ncols=True, mininterval=2.0, disable=not t.progress_bar)
        next_eval = (self.step // int(t.eval_every) + 1) * int(t.eval_every)
        next_ckpt = (self.step // int(t.checkpoint_every) + 1) * int(t.checkpoint_every)
        next_keep = (self.step // self.keep_every + 1) * self.keep_every if self.keep_every else 0
        t0, step0 = time.time(), self.step
        on_collect = self.parts.on_collect
        if on_collect is not None:  # exploration schedules resume from the saved step
            on_collect(self.step)
        recent: list[float] = []
        stats: dict[str, float] = {}
        for data in collector:
            data = data.reshape(-1)
            self.buffer.extend(data.select(*self.loss.in_keys, strict=False))  # only what the loss reads
            self.step += data.numel()
            if on_collect is not None:
                on_collect(self.step)
            done = data["next", "done"].reshape(-1)
            if done.any():
                ep = data["next", "episode_reward"].reshape(-1)[done].tolist()
                recent = (recent + ep)[-20:]
                for r in ep:
                    self.history["train"].append([self.step, r])
                self.logger.log_scalar("train/episode_reward", float(np.mean(ep)), step=self.step)
            if self.step >= int(t.init_random_steps) and len(self.buffer) >= min_buffer:
                if credit is None:  # sync: as many updates as the batch buys, at least one
                    n_updates = max(1, int(round(float(t.utd_ratio) * data.numel())))
                else:  # async / multi: floor(utd * frames learned from) overall (wcrl.collection.UpdateCredit)
                    n_updates = credit(data.numel())
                    self.update_credit = credit.credit
                for _ in range(n_updates):
                    stats = self._update()
                push_weights(collector, self.collector_mode, self.parts.policy)
            if self.step >= next_eval or self.step >= total:
                eval_policy = self._eval_policy()
                ev = evaluate_policy(self.eval_env, eval_policy, int(t.eval_episodes), int(self.cfg.seed) + 10_000,
                                     self.eval_scenarios)
                successes = [ev["success"]]
                for w, env in self.extra_eval_envs.items():
                    ev_w = evaluate_policy(env, eval_policy, int(t.eval_episodes), int(self.cfg.seed) + 10_000)
                    ev.update({f"{w}/{k}": v for k, v in ev_w.items()})
                    successes.append(ev_w["success"])
                ev["success_worlds"] = float(np.mean(successes))
                self.history["eval"].append([self.step, ev["return"], ev["success"], ev["crash"]])
                for k, v in ev.items():
                    self.logger.log_scalar(f"eval/{k}", v, step=self.step)
                score = tuple(float(ev[k]) for k in self.best_metric)
                if score > self.best_score:
                    self.best_score, self.best = score, ev["return"]
                    self.save("best.pt")
                next_eval += int(t.eval_every)
            save_last = self.step >= next_ckpt or self.step >= total
            keep = bool(self.keep_every) and self.step >= next_keep
            state = self.state() if save_last or keep else None  # built once when both are due
            if save_last:
                self.save("last.pt", state)
                next_ckpt += int(t.checkpoint_every)
            if keep:
                self.save(f"step_{self.step}.pt", state)  # kept: never overwritten
                next_keep += self.keep_every
            sps = (self.step - step0) / max(1e-9, time.time() - t0)
            for k, v in stats.items():
                self.logger.log_scalar(f"train/{k}", float(v), step=self.step)
            stats = {}
            bar.update(data.numel())
            bar.set_postfix(sps=f"{sps:.0f}", ret=f"{np.mean(recent):.1f}" if recent else "-", best=f"{self.best:.1f}")
            if self.step >= total:
                break
        bar.close()
        self.save("last.pt")
        (self.run_dir / "history.json").write_text(json.dumps(self.history))
        self.plot()
        return self.summary()

    def summary(self) -> dict:
        return {"step": self.step, "updates": self.updates, "best_eval_return": self.best,
                "best_metric": list(self.best_metric), "best_score": list(self.best_score),
                "last_eval": self.history["eval"][-1] if self.history["eval"] else None}

    def plot(self) -> None:
        plot_history(self.history, self.run_dir / "learning_curve.png",
                     f"{self.cfg.algo.name} on {self.cfg.world.name} (seed {self.cfg.seed})", int(self.cfg.train.eval_episodes))

    def close(self) -> None:
        for env in [getattr(self, "env", None), getattr(self, "eval_env", None),
                    *getattr(self, "extra_eval_envs", {}).values()]:
            if env is not None:
                env.close()


def plot_history(history: dict, path: Path, title: str, eval_episodes: int = 5) -> None:
    """Learning curve: smoothed training-episode returns and the periodic evaluations."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    if history["train"]:
        tr = np.asarray(history["train"])
        k = max(1, len(tr) // 50)
        smooth = np.convolve(tr[:, 1], np.ones(k) / k, mode="valid")
        ax.plot(tr[k - 1:, 0], smooth, label=f"training episodes (mean of {k})", alpha=0.8)
    if history["eval"]:
        ev = np.asarray(history["eval"])
        ax.plot(ev[:, 0], ev[:, 1], "o-", label=f"evaluation ({eval_episodes} episodes, deterministic)")
    ax.set_xlabel("env steps")
    ax.set_ylabel("episode return")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def train(cfg: DictConfig, run_dir: Path) -> dict:
    from .validation import validate

    validate("train", cfg)  # every setting checked before anything is built (one-line ConfigError)
    run_dir.mkdir(parents=True, exist_ok=True)
    trainer = Trainer(cfg, run_dir)
    try:
        out = trainer.run()
    finally:
        trainer.close()
    print(json.dumps(out))
    return out


@hydra.main(config_path=CONFIG_PATH, config_name="train", version_base="1.3")
def main(cfg: DictConfig) -> float:
    from hydra.core.hydra_config import HydraConfig

    from .cli import one_line_errors

    with one_line_errors():  # a bad setting: one "error: <key>: ..." line, exit 2
        out = train(cfg, Path(HydraConfig.get().runtime.output_dir))
    return out["best_score"][0]  # the sweepers' objective: train.best_metric's first entry


if __name__ == "__main__":
    from .cli import run as _run_cli

    _run_cli(main)  # a bad value or override: one line and exit 2 (HYDRA_FULL_ERROR=1: the traceback)
