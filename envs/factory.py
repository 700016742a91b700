"""Build a (transformed) wheelchair env from a Hydra/OmegaConf config or a plain mapping.

``make_env(cfg)`` reads the groups of ``conf/``: ``world``, ``robot``, ``sensors`` (range sensors,
the observation entries and the history length), ``physics``, ``randomization`` and ``task``
(task and reward settings). It returns ``TransformedEnv(WheelchairEnv, ObservationAssembler
[+ CatFrames])``; for shared control (``task=shared_control``: ``task.reward.mode ==
"shared_control"``) a :class:`~wcrl.envs.shared_control.SharedControlEnv` with the simulated user
(``task.user_model`` + ``cfg.user``), the risk, the user prior and the 17-value observation of
``task.observation`` (see :mod:`wcrl.envs.shared_control`). ``make_env(cfg, num_envs=N)``
batches N chairs natively in one process; ``make_batched_env`` wraps unbatched envs in a
``SerialEnv`` or ``ParallelEnv`` (one PyBullet client per worker), seeding worker ``i`` with
``seed + i``.
"""
from __future__ import annotations

import functools
from typing import Any, Mapping

from torchrl.envs import CatFrames, Compose, ParallelEnv, SerialEnv, TransformedEnv

from .transforms import ObservationAssembler
from .wheelchair_env import WheelchairEnv


def _plain(cfg: Any) -> Any:
    try:
        from omegaconf import DictConfig, ListConfig, OmegaConf

        if isinstance(cfg, (DictConfig, ListConfig)):
            return OmegaConf.to_container(cfg, resolve=True)
    except ImportError:  # pragma: no cover
        pass
    return cfg


def make_base_env(cfg: Mapping, seed: int | None = None, num_envs: int | None = None) -> WheelchairEnv:
    cfg = _plain(cfg)
    world = cfg.get("world", {}) or {}
    name = world.get("name", "wst_train") if isinstance(world, Mapping) else world
    task = dict(cfg.get("task", {}).get("task", {}) or {})
    if isinstance(world, Mapping) and world.get("max_steps") is not None and task.get("max_steps") is None:
        task["max_steps"] = world["max_steps"]  # world=... max_steps=N overrides the world file
    sensors = cfg.get("sensors", {}) or {}
    return WheelchairEnv(
        world=world.get("file") or name if isinstance(world, Mapping) else name,
        robot=cfg.get("robot"),
        range_sensors=sensors.get("range_sensors"),
        physics=cfg.get("physics"),
        randomization=cfg.get("randomization"),
        task=task,
        reward=cfg.get("task", {}).get("reward"),
        seed=cfg.get("seed", 0) if seed is None else seed,
        num_envs=num_envs,
    )


def make_env(cfg: Mapping, seed: int | None = None, num_envs: int | None = None) -> TransformedEnv:
    """The env with its observation assembled as configured in ``cfg.sensors``.

    ``num_envs`` chairs in one natively batched env (see :class:`WheelchairEnv`), or None.
    Shared control (``task.reward.mode == "shared_control"``): the user, noise, risk and prior
    transforms and the ``task.observation`` of :mod:`wcrl.envs.shared_control` instead."""
    cfg = _plain(cfg)
    if is_shared_control(cfg):
        return _make_shared_control(cfg, seed, num_envs)
    base = make_base_env(cfg, seed, num_envs)
    sensors = cfg.get("sensors", {}) or {}
    entries = sensors.get("observation")
    if not entries:
        raise ValueError("config sensors.observation is empty: list the observation entries")
    transforms = [ObservationAssembler(entries)]
    history = int(sensors.get("history", 1))
    if history < 1:
        raise ValueError(f"sensors.history must be >= 1, got {history}")
    if history > 1:  # the current observation plus the past ones (Sec. 3.5.2, "+2 past")
        transforms.append(CatFrames(N=history, dim=-1, in_keys=["observation"], out_keys=["observation"]))
    return TransformedEnv(base, Compose(*transforms))


def is_shared_control(cfg: Mapping) -> bool:
    """The task is shared control (``task.reward.mode == "shared_control"``)."""
    task = cfg.get("task", {}) or {}
    return ((task.get("reward") or {}).get("mode") if isinstance(task, Mapping) else None) == "shared_control"


def _make_shared_control(cfg: Mapping, seed: int | None, num_envs: int | None):
    from .shared_control import make_shared_control_env, user_config

    if user_config(cfg) is None:  # fail before any simulator is built
        raise ValueError("shared control needs a simulated user: user=optimal|shaky|laggy|twitchy")
    base = make_base_env(cfg, seed, num_envs)
    try:
        return make_shared_control_env(cfg, base, seed)
    except BaseException:
        base.close()
        raise


def make_batched_env(cfg: Mapping, num_envs: int, parallel: bool = False, seed: int | None = None):
    """``num_envs`` copies of :func:`make_env` in a SerialEnv or ParallelEnv (one client each)."""
    cfg = _plain(cfg)
    seed = cfg.get("seed", 0) if seed is None else seed
    fns = [functools.partial(make_env, cfg, seed + i) for i in range(num_envs)]
    cls = ParallelEnv if parallel else SerialEnv
    return cls(num_envs, fns)
