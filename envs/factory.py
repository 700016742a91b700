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
``seed + i``. ``make_train_env(cfg, num_envs, seed)`` adds the algo's env transforms and the episode
statistics: the env a policy is trained in (``wcrl.train``) and evaluated in (``wcrl.eval``).

The task options are the ``task`` group's top-level keys (``task.crash_range``, ...; the reward is
``task.reward``); a stored config in the older ``task.task.*`` layout is lifted on the way in
(:func:`wcrl.config.lift_task_keys`).
"""
from __future__ import annotations

import functools
from typing import Any, Mapping

from torchrl.envs import CatFrames, Compose, ParallelEnv, SerialEnv, TransformedEnv

from .transforms import ObservationAssembler
from .wheelchair_env import WheelchairEnv


def _plain(cfg: Any) -> Any:
    """``cfg`` as plain data, resolved, in the current layout (:func:`wcrl.config.lift_task_keys`:
    a stored config's ``task.task.*`` becomes ``task.*``)."""
    from omegaconf import DictConfig, ListConfig, OmegaConf

    from wcrl.config import lift_task_keys

    if isinstance(cfg, (DictConfig, ListConfig)):
        cfg = OmegaConf.to_container(lift_task_keys(cfg), resolve=True)
    elif isinstance(cfg, Mapping):
        cfg = lift_task_keys(dict(cfg))
    return cfg


def task_options(cfg: Mapping) -> dict:
    """The :class:`~wcrl.tasks.navigation.TaskConfig` options of a (plain) config: the ``task`` group
    without its sub-nodes (``reward``, and shared control's ``user_model``, ``prior``, ``risk``,
    ``observation``: :data:`wcrl.config.TASK_SUBNODES`)."""
    from wcrl.config import TASK_SUBNODES

    task = cfg.get("task", {}) or {}
    return {k: v for k, v in dict(task).items() if k not in TASK_SUBNODES}


def _generator_config(cfg: Mapping):
    """The procedural generator's settings: ``world.generator`` with ``world=procedural``, else the
    packaged ``conf/world/procedural.yaml``'s."""
    from wcrl.sim.generator import GeneratorConfig

    world = cfg.get("world", {}) or {}
    gen = world.get("generator") if isinstance(world, Mapping) else None
    if gen is None:
        from importlib.resources import files

        from omegaconf import OmegaConf

        gen = OmegaConf.to_container(OmegaConf.load(files("wcrl.conf") / "world" / "procedural.yaml"))["generator"]
    return GeneratorConfig.from_mapping(gen)


def world_mix(cfg: Mapping, worlds: Mapping | None = None):
    """The :class:`~wcrl.tasks.navigation.WorldMix` of ``worlds`` ({name or world file: weight}, e.g.
    ``train.worlds``), or of ``world=procedural`` alone; None for a single world file."""
    from wcrl.sim.world import load_world
    from wcrl.tasks.navigation import WorldMix

    world = cfg.get("world", {}) or {}
    name = world.get("name") if isinstance(world, Mapping) else world
    if not worlds:
        if name != "procedural":
            return None
        gen = _generator_config(cfg)
        return WorldMix([("procedural", 1.0, gen)], gen.regenerate_every)
    entries, gen = [], None
    for key, weight in dict(worlds).items():
        if not isinstance(weight, (int, float)) or isinstance(weight, bool):
            raise ValueError(f"train.worlds.{key}: the weight must be a number, got {weight!r}")
        if key == "procedural":
            gen = _generator_config(cfg)
            entries.append((key, float(weight), gen))
        else:
            entries.append((key, float(weight), load_world(key)))
    return WorldMix(entries, gen.regenerate_every if gen is not None else 20)


def make_base_env(cfg: Mapping, seed: int | None = None, num_envs: int | None = None, worlds: Mapping | None = None) -> WheelchairEnv:
    """The raw env of ``cfg``; ``worlds`` ({world: weight}, ``train.worlds``): each chair draws its
    world from that mix (see :func:`world_mix`)."""
    cfg = _plain(cfg)
    world = cfg.get("world", {}) or {}
    name = world.get("name", "wst_train") if isinstance(world, Mapping) else world
    task = task_options(cfg)
    if isinstance(world, Mapping) and world.get("max_steps") is not None and task.get("max_steps") is None:
        task["max_steps"] = world["max_steps"]  # world=... max_steps=N overrides the world file
    sensors = cfg.get("sensors", {}) or {}
    seed = cfg.get("seed", 0) if seed is None else seed
    mix = world_mix(cfg, worlds)
    if mix is not None:
        import numpy as np

        first = mix.entries[0][2]
        if not hasattr(first, "walls"):  # a generator: build the clients around one of its worlds
            from wcrl.sim.generator import generate_world

            first = generate_world(first, np.random.default_rng(seed)).world
        base_world = first
    else:
        base_world = world.get("file") or name if isinstance(world, Mapping) else name
    return WheelchairEnv(
        world=base_world,
        robot=cfg.get("robot"),
        range_sensors=sensors.get("range_sensors"),
        physics=cfg.get("physics"),
        randomization=cfg.get("randomization"),
        task=task,
        reward=cfg.get("task", {}).get("reward"),
        seed=seed,
        num_envs=num_envs,
        worlds=mix,
    )


def make_env(cfg: Mapping, seed: int | None = None, num_envs: int | None = None, worlds: Mapping | None = None) -> TransformedEnv:
    """The env with its observation assembled as configured in ``cfg.sensors``.

    ``num_envs`` chairs in one natively batched env (see :class:`WheelchairEnv`), or None.
    Shared control (``task.reward.mode == "shared_control"``): the user, noise, risk and prior
    transforms and the ``task.observation`` of :mod:`wcrl.envs.shared_control` instead."""
    cfg = _plain(cfg)
    if is_shared_control(cfg):
        return _make_shared_control(cfg, seed, num_envs)
    base = make_base_env(cfg, seed, num_envs, worlds)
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


def make_train_env(cfg: Mapping, num_envs: int | None, seed: int, worlds: Mapping | None = None) -> TransformedEnv:
    """The env of :func:`make_env` with the algo's env transforms and episode statistics: the env a
    policy of ``cfg`` is trained and evaluated in (``wcrl.train``, :func:`wcrl.eval.load_policy`).

    ``algo.env_transforms`` is a list of Hydra ``_target_`` configs (e.g. DQN's
    ``wcrl.envs.DiscreteActions``, the agreeability reward), instantiated afresh for each env through
    the allowlist of :mod:`wcrl.safe_config`; missing or null is empty. Episode statistics
    (``episode_reward``, ``step_count``) come last, so returns include reward terms the algo's
    transforms add. ``worlds`` ({world: weight}, ``train.worlds``): see :func:`world_mix`."""
    from omegaconf import DictConfig, OmegaConf
    from torchrl.envs import RewardSum, StepCounter

    from wcrl.safe_config import instantiate

    if isinstance(worlds, DictConfig):
        worlds = OmegaConf.to_container(worlds, resolve=True)
    env = make_env(cfg, seed=seed, num_envs=num_envs, worlds=worlds)
    algo = cfg.get("algo") if isinstance(cfg, Mapping) else None
    transforms = (OmegaConf.select(cfg, "algo.env_transforms", default=None) if isinstance(cfg, DictConfig)
                  else (algo or {}).get("env_transforms") if isinstance(algo, Mapping) else None)
    for i, t_cfg in enumerate(transforms or []):
        env.append_transform(instantiate(t_cfg, where=f"algo.env_transforms[{i}]"))  # allowlisted targets only
    env.append_transform(Compose(RewardSum(in_keys=["reward"], out_keys=["episode_reward"]), StepCounter()))
    return env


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
