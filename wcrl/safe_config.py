"""A loaded config is data, never code: every ``_target_`` and ``builder`` resolves through an allowlist.

Hydra's ``instantiate`` imports and calls whatever ``_target_`` names (``builtins.open``,
``os.makedirs``, ...), and ``hydra.utils.get_method`` imports any module. A config stored in a
checkpoint, or given on the command line, reaches both (``algo.env_transforms``, ``algo.loss``,
``algo.target_update``, ``user``, ``logger``, ``algo.builder``). Everything the project builds is
named here; anything else is refused with :class:`UnsafeConfigError` *before* any import:

* :data:`ALLOWED_TARGETS`: the ``_target_`` classes (wcrl, torchrl, tensordict, torch);
* :data:`BUILDERS`: the registry of ``algo.builder`` / ``baseline.builder`` names.

:func:`instantiate` checks every ``_target_`` in the node (nested ones included, after resolving
interpolations) and instantiates the resolved copy, so the value checked is the value used.
:func:`register_target` / :func:`register_builder` extend the lists from code (a plugin, a test),
never from a file. :func:`config_from_text` parses a checkpoint's stored YAML with the limits of
:mod:`wcrl.safe_yaml` (no aliases, bounded size and depth) and checks it.
"""
from __future__ import annotations

from typing import Any, Callable, Mapping

from omegaconf import DictConfig, ListConfig, OmegaConf

ALLOWED_TARGETS: set[str] = {
    # simulated users (conf/user/*.yaml)
    "wcrl.envs.users.OptimalUser", "wcrl.envs.users.ShakyUser", "wcrl.envs.users.LaggyUser",
    "wcrl.envs.users.TwitchyUser", "wcrl.envs.head_user.HeadControlUser",
    # algo.env_transforms
    "wcrl.envs.DiscreteActions", "wcrl.envs.discrete.DiscreteActions",
    "wcrl.envs.agreeability.AgreeabilityReward", "wcrl.envs.AgreeabilityReward",
    # algo.loss
    "wcrl.losses.fast_sac.FastSACLoss", "wcrl.losses.FastSACLoss",
    "wcrl.losses.UserCompliantSACLoss", "wcrl.losses.user_compliant_sac.UserCompliantSACLoss",
    "torchrl.objectives.SACLoss", "torchrl.objectives.DQNLoss",
    # algo.target_update
    "torchrl.objectives.SoftUpdate", "torchrl.objectives.HardUpdate", "wcrl.losses.FusedSoftUpdate",
    "wcrl.losses.target_update.FusedSoftUpdate",
    # logger
    "torchrl.record.loggers.CSVLogger", "torchrl.record.loggers.TensorboardLogger", "torchrl.record.loggers.WandbLogger",
    "torchrl.record.loggers.csv.CSVLogger", "torchrl.record.loggers.tensorboard.TensorboardLogger",
    "torchrl.record.loggers.wandb.WandbLogger",
}

BUILDERS: dict[str, str] = {  # config name -> module:function (imported only from this table)
    "wcrl.algos.build_sac": "wcrl.algos:build_sac",
    "wcrl.algos.build_dqn": "wcrl.algos:build_dqn",
    "wcrl.baselines.build_dlaff": "wcrl.baselines:build_dlaff",
    "wcrl.baselines.dlaff.build_dlaff": "wcrl.baselines.dlaff:build_dlaff",
    "wcrl.baselines.dwa.build_dwa_planner": "wcrl.baselines.dwa:build_dwa_planner",
}
_BUILDER_FUNCS: dict[str, Callable] = {}

# Hydra's own instantiate keys; any other key starting with "_" and ending with "_" is refused
_HYDRA_KEYS = {"_target_", "_partial_", "_recursive_", "_convert_", "_args_"}


class UnsafeConfigError(ValueError):
    """A config entry that would import or run something outside the allowlist."""


def register_target(name: str) -> None:
    """Allow one more ``_target_`` (from code only)."""
    ALLOWED_TARGETS.add(str(name))


def register_builder(name: str, func: Callable) -> None:
    """Register an algo/baseline builder under ``name`` (from code only)."""
    _BUILDER_FUNCS[str(name)] = func


def _plain(node: Any, where: str) -> Any:
    if isinstance(node, (DictConfig, ListConfig)):
        from .config import register_resolvers

        register_resolvers()  # ${neg:} / ${deg2rad:} of the stored sensor configs
        try:
            return OmegaConf.to_container(node, resolve=True)
        except Exception as exc:  # an interpolation that does not resolve
            raise UnsafeConfigError(f"{where}: cannot resolve the config: {' '.join(str(exc).split())}") from None
    return node


def check_targets(node: Any, where: str = "config") -> None:
    """Raise :class:`UnsafeConfigError` for any ``_target_`` (at any depth) outside :data:`ALLOWED_TARGETS`."""
    stack = [(_plain(node, where), where)]
    while stack:
        n, w = stack.pop()
        if isinstance(n, Mapping):
            if "_target_" in n:
                t = n["_target_"]
                if not isinstance(t, str) or t not in ALLOWED_TARGETS:
                    raise UnsafeConfigError(f"{w + '.' if w else ''}_target_: {t!r} is not allowed; allowed: {sorted(ALLOWED_TARGETS)}")
                odd = sorted(k for k in n if isinstance(k, str) and k.startswith("_") and k.endswith("_") and k not in _HYDRA_KEYS)
                if odd:
                    raise UnsafeConfigError(f"{w}: unknown instantiate key(s) {odd}; allowed: {sorted(_HYDRA_KEYS)}")
            for k, v in n.items():
                if isinstance(v, (Mapping, list, tuple)):
                    stack.append((v, f"{w}.{k}" if w else str(k)))
        elif isinstance(n, (list, tuple)):
            for i, v in enumerate(n):
                if isinstance(v, (Mapping, list, tuple)):
                    stack.append((v, f"{w}[{i}]"))


def instantiate(node: Any, *args, where: str = "config", **kwargs) -> Any:
    """``hydra.utils.instantiate`` of ``node`` after :func:`check_targets` (on the resolved copy, which is
    what is instantiated). Keyword arguments are passed through (plain values, not configs)."""
    import hydra

    plain = _plain(node, where)
    if not isinstance(plain, Mapping) or "_target_" not in plain:
        raise UnsafeConfigError(f"{where}: expected a mapping with a _target_, got {type(plain).__name__}")
    check_targets(plain, where)
    for k, v in kwargs.items():
        check_targets(v, f"{where}({k}=)")
    return hydra.utils.instantiate(OmegaConf.create(dict(plain)), *args, **kwargs)


def get_class(name: Any, where: str = "_target_") -> type:
    """The allowed class ``name`` (``hydra.utils.get_class`` after the allowlist)."""
    import hydra

    if not isinstance(name, str) or name not in ALLOWED_TARGETS:
        raise UnsafeConfigError(f"{where}: {name!r} is not allowed; allowed: {sorted(ALLOWED_TARGETS)}")
    return hydra.utils.get_class(name)


def get_builder(name: Any, where: str = "algo.builder") -> Callable:
    """The builder registered as ``name`` (never an arbitrary import)."""
    if isinstance(name, str) and name in _BUILDER_FUNCS:
        return _BUILDER_FUNCS[name]
    if not isinstance(name, str) or name not in BUILDERS:
        raise UnsafeConfigError(f"{where}: {name!r} is not a known builder; allowed: {sorted(set(BUILDERS) | set(_BUILDER_FUNCS))}")
    import importlib

    module, func = BUILDERS[name].split(":")
    return getattr(importlib.import_module(module), func)


def check_config(cfg: Any, where: str = "config") -> None:
    """Every ``_target_`` of ``cfg`` and its ``algo.builder`` / ``baseline.builder`` are allowed."""
    check_targets(cfg, where)
    for key in ("algo.builder", "baseline.builder"):
        b = OmegaConf.select(cfg, key, default=None) if isinstance(cfg, DictConfig) else None
        if b is not None:
            get_builder_name_ok(b, f"{where}.{key}" if where else key)


def get_builder_name_ok(name: Any, where: str) -> None:
    if not (isinstance(name, str) and (name in BUILDERS or name in _BUILDER_FUNCS)):
        raise UnsafeConfigError(f"{where}: {name!r} is not a known builder; allowed: {sorted(set(BUILDERS) | set(_BUILDER_FUNCS))}")


def config_from_text(text: Any, source: str) -> DictConfig:
    """The training config stored in a checkpoint (``OmegaConf.to_yaml`` text) as a DictConfig,
    parsed within :mod:`wcrl.safe_yaml`'s limits and checked by :func:`check_config`."""
    import yaml

    from .safe_yaml import YAMLInputError, check_yaml_text, one_line

    if not isinstance(text, str):
        raise UnsafeConfigError(f"{source}: the stored config is a {type(text).__name__}, expected YAML text")
    try:
        check_yaml_text(text, f"{source}: config", max_bytes=1024 * 1024)
        cfg = OmegaConf.create(text)
    except YAMLInputError as exc:
        raise UnsafeConfigError(str(exc)) from None
    except (yaml.YAMLError, Exception) as exc:  # noqa: BLE001 (OmegaConf's own errors)
        raise UnsafeConfigError(f"{source}: the stored config is not valid YAML: {one_line(exc)}") from None
    if not isinstance(cfg, DictConfig):
        raise UnsafeConfigError(f"{source}: the stored config is not a mapping")
    check_config(cfg, f"{source}: config")
    return cfg
