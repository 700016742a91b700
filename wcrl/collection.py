"""Where :mod:`wcrl.train` learns (``train.device``) and how it collects (``train.collector``).

``train.device``: ``auto`` (``cuda`` when PyTorch sees a GPU, else ``cpu``) | ``cpu`` | ``cuda`` | ``cuda:N``.
The networks, the loss (with its target networks), the optimizers and the replay storage
(``LazyTensorStorage(device=...)``) live on it. The simulator stays on the CPU: the collector gets
``env_device=cpu``, ``storing_device=cpu`` and ``policy_device=cpu``, so it steps a CPU copy of the
policy, which TorchRL refreshes from the learner's at each ``update_policy_weights_()``; the
in-training evaluation runs a CPU mirror of the evaluation policy (refreshed before each evaluation).
Checkpoints hold CPU tensors whatever the device (and are loaded with ``map_location="cpu"``), so a
run trained on a GPU resumes, evaluates and exports on a CPU-only machine and the other way round.

``train.collector``:

* ``sync`` (default): TorchRL's ``Collector`` in the training process over the natively batched env
  (``train.num_envs`` chairs): env steps and gradient updates alternate. The default behaviour of
  ``python -m wcrl.train``, bit for bit (same seed, same run).
* ``async``: TorchRL's ``AsyncCollector``: one worker process builds its own batched env of
  ``train.num_envs`` chairs (PyBullet clients are per process) and steps it while the training
  process updates on the previous batch.
* ``multi``: TorchRL's ``MultiAsyncCollector`` over ``train.collector_workers`` worker processes
  (null: one per CPU core the process may use, less one for the learner, rounded down to a divisor of
  ``num_envs``), each
  with a batched env of ``num_envs / workers`` chairs (``num_envs`` must divide evenly), so the total
  number of chairs, and the per-chair batch length ``frames_per_batch / num_envs``, are those of
  ``sync``; each worker's batch is ``frames_per_batch / workers`` transitions and is learned from as it
  arrives.

Update-to-data ratio. ``sync`` runs ``max(1, round(utd_ratio * batch))`` updates after each batch (as
before). ``async`` / ``multi`` keep a running credit: after each batch received once learning has
started they run ``floor(credit + utd_ratio * batch)`` updates and carry the fraction, so at every
moment ``|updates - utd_ratio * frames learned from| < 1`` (exact, not only on average; the credit is
checkpointed). With the defaults (``utd_ratio * frames_per_batch`` an integer) the three modes run the
same number of updates per transition.

Staleness (``async`` / ``multi``). A worker starts its next batch as soon as its last one is handed
over, and the learner pushes its weights to the workers' shared-memory copy after every round of
updates (``update_policy_weights_`` waits for the workers' acknowledgement), also mid-batch. A
transition is therefore produced by a policy at most one round of updates behind the learner:
``ceil(utd_ratio * worker batch)`` gradient steps (16 with the defaults) where ``sync`` is 0 behind.
The first batches: the collector decides "random or policy" when it asks a worker for a batch, so
``multi`` collects up to ``workers - 1`` batches more of random warm-up than ``init_random_steps``.

Seeds and resume (``async`` / ``multi``). Worker ``i`` seeds its env with :func:`worker_seed`: the run's
seed for worker 0 of a fresh run (so ``async`` sees the same episodes as ``sync``), else a
``SeedSequence`` of (seed, resume step, worker). The trainer counts the transitions it receives (the
collector's own frame counter starts at 0 in every session and always equals ``step - resume step``):
transitions a worker had collected but not handed over at a checkpoint or a kill are not in the step
count nor in the buffer, and episodes in flight restart from a reset, as with ``sync``. The workers'
env generators are not checkpointed (they live in other processes): a resumed run draws its episodes
from the new seed. A worker also seeds its torch generator (its random warm-up actions, the policy's
exploration noise) from its env seed (:func:`worker_torch_seed`), whatever the start method. Runs with
worker processes are not bit-reproducible (the policy lag depends on timing).

``train.collector_start`` (``async`` / ``multi``): ``auto`` (default) forks the workers from the training
process where that is safe (:func:`fork_is_safe`: Linux, a CPU learner, CUDA never initialised, no other
Python thread): a worker then starts with the interpreter and imports of the training process (about
0.6 s to its first batch on 2 busy cores) instead of a fresh interpreter importing torch, TorchRL and
wcrl (about 4 s); else, and with ``spawn``, they are spawned (TorchRL's default start method).
"""
from __future__ import annotations

import contextlib
import os
import sys
from typing import Any, Callable

import numpy as np
import torch

COLLECTORS = ("sync", "async", "multi")
START_METHODS = ("auto", "spawn")  # train.collector_start
SWITCH_INTERVAL = 5e-4  # s, the GIL switch interval of a collector worker


def resolve_device(spec: Any) -> torch.device:
    """``train.device`` as a ``torch.device``: auto | cpu | cuda | cuda:N (ValueError naming what is available)."""
    spec = "auto" if spec is None else str(spec).strip().lower()
    if spec == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        dev = torch.device(spec)
    except (RuntimeError, ValueError):
        raise ValueError(f"train.device must be auto, cpu, cuda or cuda:N, got {spec!r}") from None
    if dev.type == "cpu":
        return torch.device("cpu")
    if dev.type != "cuda":
        raise ValueError(f"train.device must be auto, cpu, cuda or cuda:N, got {spec!r}")
    if not torch.cuda.is_available():
        raise ValueError(f"train.device={spec}: PyTorch sees no CUDA device (torch {torch.__version__}); use cpu or auto")
    n = torch.cuda.device_count()
    index = 0 if dev.index is None else dev.index
    if index >= n:
        raise ValueError(f"train.device={spec}: only {n} CUDA device(s) (cuda:0..cuda:{n - 1})")
    return torch.device("cuda", index)


def available_cores() -> int:
    """CPU cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def collector_workers(mode: str, num_envs: int, workers: int | None) -> int:
    """Worker processes of ``train.collector``: 0 (sync), 1 (async) or ``train.collector_workers`` (multi;
    null: the largest divisor of ``num_envs`` not above the cores less one for the learner, at least 1);
    ``num_envs`` must be a multiple of the workers."""
    if mode not in COLLECTORS:
        raise ValueError(f"train.collector must be one of {list(COLLECTORS)}, got {mode!r}")
    if mode == "sync":
        return 0
    if mode == "async":
        return 1
    if workers:
        n = int(workers)
    else:
        cap = max(1, available_cores() - 1)
        n = max(d for d in range(1, min(num_envs, cap) + 1) if num_envs % d == 0)
    if n < 1 or num_envs % n:
        raise ValueError(f"train.collector=multi: train.num_envs={num_envs} chairs cannot be split evenly over "
                         f"{n} worker(s) (train.collector_workers)")
    return n


def worker_seed(seed: int, step: int, index: int) -> int:
    """Env seed of collector worker ``index`` in a session starting at env step ``step``."""
    if step == 0 and index == 0:
        return int(seed)
    return int(np.random.SeedSequence([int(seed), int(step), int(index)]).generate_state(1)[0])


def worker_torch_seed(env_seed: int) -> int:
    """Seed of a worker's torch generator: derived from its env seed, a stream apart from the learner's."""
    return int(np.random.SeedSequence([int(env_seed), 1]).generate_state(1)[0])


def fork_is_safe(device: torch.device) -> bool:
    """Whether collector workers may be forked from this process: Linux, a CPU learner and CUDA never
    initialised here, and no Python thread but this one (a lock another holds would stay held in the worker:
    a logger's threads, or the queue threads an earlier collector of this process left, make workers spawn)."""
    import threading

    return (sys.platform.startswith("linux") and device.type == "cpu" and not torch.cuda.is_initialized()
            and threading.active_count() == 1)


@contextlib.contextmanager
def start_method(fork: bool):
    """TorchRL's collectors start their workers with the global start method (``import torchrl`` sets
    ``spawn``): ``fork`` while this context is open when ``fork``, the previous one after it."""
    import multiprocessing

    if not fork:
        yield
        return
    previous = multiprocessing.get_start_method(allow_none=True)
    multiprocessing.set_start_method("fork", force=True)
    try:
        yield
    finally:
        multiprocessing.set_start_method(previous, force=True)


class EnvFactory:
    """A picklable callable that builds a training env in a collector's worker process:
    ``make(cfg, num_envs, seed, worlds=worlds)`` with ``cfg`` carried as a resolved container."""

    def __init__(self, make: Callable, cfg, num_envs: int, seed: int, worlds=None):
        from omegaconf import DictConfig, OmegaConf

        self.make, self.num_envs, self.seed, self.worlds = make, int(num_envs), int(seed), worlds
        self.cfg = OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else cfg

    def __call__(self):
        from omegaconf import OmegaConf

        from wcrl.config import register_resolvers

        register_resolvers()
        torch.set_num_threads(1)
        # a forked worker would otherwise share the learner's generator state (and every worker the same one)
        torch.manual_seed(worker_torch_seed(self.seed))
        # the worker's main thread steps PyBullet (which keeps the GIL); TorchRL's weight receiver thread gets it
        # within this interval instead of Python's 5 ms, so the learner's push_weights waits ~1 ms, not ~6
        sys.setswitchinterval(SWITCH_INTERVAL)
        return self.make(OmegaConf.create(self.cfg), self.num_envs, self.seed, worlds=self.worlds)


def cpu_weights(module: torch.nn.Module):
    """The parameters and buffers of ``module`` as a TensorDict on the CPU (the learner's, for the workers)."""
    from tensordict import TensorDict

    return TensorDict.from_module(module).data.to("cpu")  # no copy of tensors already on the CPU


def make_collector(mode: str, *, env, make_env: Callable, cfg, policy: torch.nn.Module, frames: int, total_frames: int,
                   init_random: int, device: torch.device, seed: int, step: int, workers: int | None, threads: int,
                   worlds=None, start: str = "auto"):
    """The TorchRL collector of ``train.collector`` (see the module docstring).

    ``sync``: ``Collector(env, policy, ...)`` exactly as before on the CPU; with a GPU learner the
    collector's devices are set so that it runs its own CPU copy of ``policy``. ``async`` / ``multi``:
    worker processes (``start``: ``train.collector_start``) build their envs with ``make_env`` (``env`` is
    not used), ``policy`` is sent as a CPU copy whose weights :func:`push_weights` refreshes."""
    import copy

    from torchrl.collectors import AsyncCollector, Collector, MultiAsyncCollector

    init = init_random if init_random > 0 else None
    if mode == "sync":
        devices = {} if device.type == "cpu" else {"env_device": "cpu", "policy_device": "cpu", "storing_device": "cpu"}
        return Collector(env, policy, frames_per_batch=frames, total_frames=total_frames, init_random_frames=init,
                         auto_register_policy_transforms=False, **devices)
    num_envs = int(env.batch_size[0]) if env.batch_size else 1
    n = collector_workers(mode, num_envs, workers)
    cpu_policy = copy.deepcopy(policy).to("cpu")
    common = dict(frames_per_batch=frames // n, total_frames=-1, init_random_frames=init, env_device="cpu",
                  policy_device="cpu", storing_device="cpu", num_threads=threads, num_sub_threads=1,
                  auto_register_policy_transforms=False)
    if start not in START_METHODS:
        raise ValueError(f"train.collector_start must be one of {list(START_METHODS)}, got {start!r}")
    with start_method(start == "auto" and fork_is_safe(device)):  # forked: well under a second to start
        if mode == "async":
            return AsyncCollector(EnvFactory(make_env, cfg, num_envs, worker_seed(seed, step, 0), worlds), cpu_policy,
                                  **common)
        fns = [EnvFactory(make_env, cfg, num_envs // n, worker_seed(seed, step, i), worlds) for i in range(n)]
        return MultiAsyncCollector(fns, cpu_policy, **common)


def push_weights(collector, mode: str, policy: torch.nn.Module) -> None:
    """After a round of updates: the collector's policy copy takes the learner's weights."""
    if mode == "sync":
        collector.update_policy_weights_()  # TorchRL: a no-op on a shared policy, else a copy from ``policy``
    else:
        collector.update_policy_weights_(cpu_weights(policy))  # into the workers' shared-memory copy


class UpdateCredit:
    """``async`` / ``multi``: how many updates a batch buys so that ``updates = floor(utd * frames learned)``."""

    def __init__(self, utd: float, credit: float = 0.0):
        self.utd, self.credit = float(utd), float(credit)

    def __call__(self, frames: int) -> int:
        self.credit += self.utd * int(frames)
        n = int(np.floor(self.credit + 1e-9))  # 1e-9: 0.999999... from rounding is a whole update
        self.credit = max(0.0, self.credit - n)
        return n
