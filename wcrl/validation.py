"""Validate an entry point's settings before anything is built: one :class:`ConfigError` per bad value.

Each entry point (``wcrl.train``, ``wcrl.evaluate``, ``wcrl.evaluate_shared``, ``wcrl.showcase``,
``wcrl.drive``, ``wcrl.baselines.run_planner``, ``wcrl.deploy.node`` / ``sim_node``) calls
:func:`validate` with its name first. A bad value raises :class:`ConfigError` whose message is one
line ``<key>: <what is allowed>, got <value>``; :mod:`wcrl.cli` prints it as ``error: ...`` and exits 2.

Checked: counts and periods are positive integers (``train.batch_size=0``, ``eval_every=0``,
``eval.episodes=-1``, ``total_steps=-5``), rates and lengths finite numbers in range
(``utd_ratio=nan``), switches booleans, names one of the known ones, and the ``train`` group has only
the keys of the packaged ``conf/train/default.yaml`` (a ``+train.typo=...`` is refused). Every
``_target_`` and builder goes through :mod:`wcrl.safe_config`'s allowlist.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Callable, Iterable

from omegaconf import DictConfig, ListConfig, OmegaConf
from omegaconf.errors import MissingMandatoryValue, OmegaConfBaseException

_MISSING = object()
BIG = 10 ** 12  # no count of the project is anywhere near


class ConfigError(ValueError):
    """A setting that is not allowed: ``key``, what is allowed, the value given."""

    def __init__(self, key: str, allowed: str, value: Any = _MISSING):
        self.key, self.allowed, self.value = key, allowed, value
        got = "" if value is _MISSING else f", got {value!r}"
        super().__init__(f"{key}: {allowed}{got}")


def _get(cfg, key: str, default: Any = _MISSING) -> Any:
    try:
        v = OmegaConf.select(cfg, key, default=default, throw_on_missing=True)
    except MissingMandatoryValue:
        raise ConfigError(key, "a value is required (e.g. " + key + "=...)") from None
    except OmegaConfBaseException as exc:
        raise ConfigError(key, f"cannot be resolved ({' '.join(str(exc).split()).split(' full_key:')[0]})") from None
    if v is _MISSING:
        raise ConfigError(key, "is missing from the config")
    if isinstance(v, (DictConfig, ListConfig)):
        return OmegaConf.to_container(v, resolve=True)
    return v


def _is_int(v: Any) -> bool:
    return not isinstance(v, bool) and (isinstance(v, int) or (isinstance(v, float) and math.isfinite(v) and v == int(v)))


def integer(cfg, key: str, lo: int = 1, hi: int = BIG, optional: bool = False, what: str | None = None) -> int | None:
    v = _get(cfg, key, None if optional else _MISSING)
    if v is None and optional:
        return None
    kind = what or ("a positive integer" if lo == 1 else "an integer >= 0" if lo == 0 else f"an integer >= {lo}")
    allowed = f"{kind}{' or null' if optional else ''}" + (f" (at most {hi})" if hi < BIG else "")
    if not _is_int(v) or not lo <= int(v) <= hi:
        raise ConfigError(key, f"must be {allowed}", v)
    return int(v)


def number(cfg, key: str, lo: float = -math.inf, hi: float = math.inf, *, lo_open: bool = False, hi_open: bool = False,
           optional: bool = False) -> float | None:
    v = _get(cfg, key, None if optional else _MISSING)
    if v is None and optional:
        return None
    rng = (("(" if lo_open else "[") + f"{lo:g}, {hi:g}" + (")" if hi_open else "]")) if (lo, hi) != (-math.inf, math.inf) else ""
    allowed = "a finite number" + (f" in {rng}" if rng else "") + (" or null" if optional else "")
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
    if ok:
        ok = (v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)
    if not ok:
        raise ConfigError(key, f"must be {allowed}", v)
    return float(v)


def boolean(cfg, key: str) -> bool:
    v = _get(cfg, key)
    if not isinstance(v, bool):
        raise ConfigError(key, "must be true or false", v)
    return v


def choice(cfg, key: str, options: Iterable[Any], optional: bool = False) -> Any:
    options = list(options)
    v = _get(cfg, key, None if optional else _MISSING)
    if v is None and optional:
        return None
    if v not in options:
        raise ConfigError(key, f"must be one of {options}{' or null' if optional else ''}", v)
    return v


def string(cfg, key: str, optional: bool = False) -> str | None:
    v = _get(cfg, key, None if optional else _MISSING)
    if v is None and optional:
        return None
    if not isinstance(v, str) or not v:
        raise ConfigError(key, "must be a non-empty string" + (" or null" if optional else ""), v)
    return v


def str_list(cfg, key: str, optional: bool = True, non_empty: bool = True) -> list[str] | None:
    v = _get(cfg, key, None if optional else _MISSING)
    if v is None and optional:
        return None
    if not isinstance(v, list) or not all(isinstance(x, str) and x for x in v) or (non_empty and not v):
        raise ConfigError(key, "must be a non-empty list of names" + (" or null" if optional else ""), v)
    return v


def known_keys(cfg, key: str, allowed: Iterable[str]) -> None:
    node = OmegaConf.select(cfg, key, default=None)
    if not isinstance(node, DictConfig):
        return
    allowed = set(allowed)
    unknown = sorted(set(node.keys()) - allowed)
    if unknown:
        raise ConfigError(f"{key}.{unknown[0]}", f"not a known setting; known: {sorted(allowed)}")


def _packaged_keys(rel: str) -> dict:
    import wcrl.conf

    return OmegaConf.to_container(OmegaConf.load(Path(wcrl.conf.__file__).parent / rel), resolve=False)


# ------------------------------------------------------------------------------------ pieces
def seed(cfg) -> None:
    integer(cfg, "seed", 0, 2 ** 32 - 1, what="an integer >= 0")


def world(cfg) -> None:
    integer(cfg, "world.max_steps", 1, 10 ** 7, optional=True)
    string(cfg, "world.name")
    string(cfg, "world.file", optional=True)


def targets(cfg) -> None:
    from .safe_config import check_config

    check_config(cfg, "")


def algo(cfg) -> None:
    from .safe_config import get_builder_name_ok

    get_builder_name_ok(_get(cfg, "algo.builder"), "algo.builder")
    string(cfg, "algo.name")
    number(cfg, "algo.gamma", 0.0, 1.0, lo_open=True)
    if OmegaConf.select(cfg, "algo.tau", default=None) is not None:
        number(cfg, "algo.tau", 0.0, 1.0, lo_open=True)
    lr = _get(cfg, "algo.lr")
    if isinstance(lr, dict):
        for k in lr:
            number(cfg, f"algo.lr.{k}", 0.0, 1.0, lo_open=True)
    else:
        number(cfg, "algo.lr", 0.0, 1.0, lo_open=True)
    hidden = _get(cfg, "algo.model.hidden")
    if not isinstance(hidden, list) or not hidden or not all(_is_int(h) and 1 <= h <= 65536 for h in hidden):
        raise ConfigError("algo.model.hidden", "must be a non-empty list of layer sizes in [1, 65536]", hidden)


def train_group(cfg) -> None:
    t = "train."
    defaults = _packaged_keys("train/default.yaml")
    known_keys(cfg, "train", defaults)
    integer(cfg, t + "total_steps", 1)
    integer(cfg, t + "num_envs", 1, 4096)
    integer(cfg, t + "frames_per_batch", 1)
    integer(cfg, t + "init_random_steps", 0)
    number(cfg, t + "utd_ratio", 0.0, 1e4, lo_open=True)
    batch = integer(cfg, t + "batch_size", 1, 10 ** 7)
    min_buf = integer(cfg, t + "min_buffer_size", 0, optional=True) or 0
    buf = integer(cfg, t + "buffer_size", 1, 10 ** 9)
    if buf < max(batch, min_buf):
        raise ConfigError(t + "buffer_size", f"must hold at least train.batch_size={batch} and train.min_buffer_size "
                          f"transitions (or no update ever runs)", buf)
    clip = _get(cfg, t + "grad_clip", None)
    if clip not in (None, False):
        number(cfg, t + "grad_clip", 0.0, lo_open=True, optional=True)
    integer(cfg, t + "eval_every", 1)
    integer(cfg, t + "eval_episodes", 1, 10 ** 6)
    integer(cfg, t + "checkpoint_every", 1)
    if _get(cfg, t + "keep_every", None) not in (None, 0):  # 0 / null: off
        integer(cfg, t + "keep_every", 1, optional=True)
    number(cfg, t + "eval_start_jitter", 0.0, 10.0)
    number(cfg, t + "eval_yaw_jitter_deg", 0.0, 180.0)
    str_list(cfg, t + "eval_scenarios")
    boolean(cfg, t + "save_buffer")
    boolean(cfg, t + "progress_bar")
    if OmegaConf.select(cfg, t + "fused_optimizer", default=None) is not None:
        boolean(cfg, t + "fused_optimizer")
    integer(cfg, t + "torch_threads", 1, 1024)
    if OmegaConf.select(cfg, t + "device", default=None) is not None:
        dev = _get(cfg, t + "device")
        if not (isinstance(dev, str) and (dev in ("auto", "cpu", "cuda") or
                                          (dev.startswith("cuda:") and dev[5:].isdigit()))):
            raise ConfigError(t + "device", "must be auto, cpu, cuda or cuda:N", dev)
    if OmegaConf.select(cfg, t + "collector", default=None) is not None:
        from .collection import COLLECTORS, START_METHODS

        mode = choice(cfg, t + "collector", COLLECTORS)
        workers = integer(cfg, t + "collector_workers", 1, 4096, optional=True)
        choice(cfg, t + "collector_start", START_METHODS, optional=True)
        n_envs = int(_get(cfg, t + "num_envs"))
        if mode == "multi" and workers and n_envs % workers:
            raise ConfigError(t + "collector_workers", f"must divide train.num_envs={n_envs} (each worker steps "
                              "num_envs / workers chairs)", workers)
    res = _get(cfg, t + "resume", None)
    if res is not None and (not isinstance(res, str) or not res):
        raise ConfigError(t + "resume", "must be auto, a checkpoint path or null", res)


def eval_common(cfg, prefix: str = "eval.") -> None:
    integer(cfg, prefix + "episodes", 1, 10 ** 6)
    boolean(cfg, prefix + "deterministic")
    number(cfg, prefix + "start_jitter", 0.0, 10.0)
    number(cfg, prefix + "yaw_jitter_deg", 0.0, 180.0)
    integer(cfg, prefix + "max_steps", 1, 10 ** 7, optional=True)
    integer(cfg, prefix + "draw_episodes", 0, 10 ** 6)


# ------------------------------------------------------------------------------------ entry points
def _train(cfg) -> None:
    seed(cfg)
    world(cfg)
    algo(cfg)
    train_group(cfg)
    targets(cfg)


def _evaluate(cfg) -> None:
    seed(cfg)
    world(cfg)
    ck = _get(cfg, "checkpoint")
    if not isinstance(ck, str) or not ck:
        raise ConfigError("checkpoint", "must be the path of a checkpoint file", ck)
    eval_common(cfg)
    str_list(cfg, "eval.scenarios")
    boolean(cfg, "eval.safety")
    number(cfg, "eval.safety_range", 0.0, 10.0, lo_open=True)
    number(cfg, "eval.safety_horizon", 0.0, 10.0, lo_open=True)
    number(cfg, "eval.safety_stop_clearance", 0.0, 1.0)
    integer(cfg, "eval.safety_resamples", 0, 1000)
    choice(cfg, "eval.safety_sampling", ("resample", "always"))
    integer(cfg, "eval.latency_samples", 1, 10 ** 7)
    integer(cfg, "eval.num_envs", 1, 256, optional=True)


def _evaluate_shared(cfg) -> None:
    from .evaluate_shared import USERS

    seed(cfg)
    world(cfg)
    a = _get(cfg, "assist")
    if a is not None and (not isinstance(a, str) or not a):
        raise ConfigError("assist", "must be a checkpoint path, dlaff_sonar, dlaff_lidar or none", a)
    users = _get(cfg, "users")
    if not isinstance(users, list) or not users or any(u not in USERS for u in users):
        raise ConfigError("users", f"must be a non-empty list of {list(USERS)}", users)
    eval_common(cfg)
    string(cfg, "eval.scenario")
    integer(cfg, "eval.num_envs", 1, 256)
    number(cfg, "eval.agreeability_k", 0.0, 1e3)
    targets(cfg)


def _showcase(cfg) -> None:
    from .evaluate_shared import USERS

    _evaluate_shared(cfg)
    integer(cfg, "episodes", 1, 10 ** 6)
    choice(cfg, "user", USERS)


def _drive(cfg) -> None:
    seed(cfg)
    world(cfg)
    str_list(cfg, "drive.scenarios")
    choice(cfg, "drive.policy", ("scripted", "random"))
    number(cfg, "drive.lookahead", 0.0, 10.0, lo_open=True)
    number(cfg, "drive.cruise", 0.0, 1.0, lo_open=True)
    number(cfg, "drive.turn_done_deg", 0.0, 180.0, lo_open=True, optional=True)
    string(cfg, "drive.out_dir")


def _planner(cfg) -> None:
    seed(cfg)
    world(cfg)
    str_list(cfg, "planner.scenarios")
    integer(cfg, "planner.episodes", 1, 10 ** 6)
    number(cfg, "planner.start_jitter", 0.0, 10.0)
    number(cfg, "planner.yaw_jitter_deg", 0.0, 180.0)
    integer(cfg, "planner.max_steps", 1, 10 ** 7, optional=True)
    integer(cfg, "planner.draw_episodes", 0, 10 ** 6)
    from .safe_config import get_builder_name_ok

    if OmegaConf.select(cfg, "baseline.builder", default=None) is not None:
        get_builder_name_ok(_get(cfg, "baseline.builder"), "baseline.builder")


def _deploy(cfg) -> None:
    d = "deploy."
    number(cfg, d + "rate_hz", 0.0, 1000.0, lo_open=True)
    number(cfg, d + "duration_s", 0.0, lo_open=True, optional=True)
    number(cfg, d + "log_every_s", 0.0, 3600.0, lo_open=True)
    string(cfg, d + "checkpoint")
    choice(cfg, d + "topics.user_type", ("joy", "twist"))
    integer(cfg, d + "joy.axis_linear", 0, 64)
    integer(cfg, d + "joy.axis_angular", 0, 64)
    number(cfg, d + "joy.scale_linear", -100.0, 100.0)
    number(cfg, d + "joy.scale_angular", -100.0, 100.0)
    number(cfg, d + "joy.deadzone", 0.0, 1.0, hi_open=True)
    integer(cfg, d + "joy.deadman_button", 0, 64, optional=True)
    s = d + "sim."
    number(cfg, s + "duration_s", 0.0, lo_open=True, optional=True)
    number(cfg, s + "cmd_timeout_s", 0.0, 60.0, lo_open=True)
    number(cfg, s + "sonar_stop_after_s", 0.0, optional=True)
    from .deploy.controller import ControllerConfig

    c = _get(cfg, d + "controller")
    try:
        ControllerConfig.from_mapping(c)
    except ValueError as exc:
        raise ConfigError(d + "controller", str(exc)) from None


ENTRY_POINTS: dict[str, Callable] = {
    "train": _train, "evaluate": _evaluate, "evaluate_shared": _evaluate_shared, "showcase": _showcase,
    "drive": _drive, "planner": _planner, "deploy": _deploy,
}


def validate(entry: str, cfg) -> None:
    """Check ``cfg`` for the entry point ``entry`` (a key of :data:`ENTRY_POINTS`); raise :class:`ConfigError`."""
    from .safe_config import UnsafeConfigError

    try:
        ENTRY_POINTS[entry](cfg)
    except UnsafeConfigError as exc:
        key, _, rest = str(exc).partition(": ")
        raise ConfigError(key, rest) from None
