"""Hydra/OmegaConf glue: custom resolvers and composing the packaged configs from Python."""
from __future__ import annotations

import math
import re

from omegaconf import OmegaConf

CONFIG_PATH = "pkg://wcrl.conf"


def register_resolvers() -> None:
    """``${neg:x}`` and ``${deg2rad:x}``, used by ``conf/sensors/*.yaml``."""
    OmegaConf.register_new_resolver("neg", lambda x: -float(x), replace=True)
    OmegaConf.register_new_resolver("deg2rad", lambda x: math.radians(float(x)), replace=True)


def compose(config_name: str = "config", overrides: list[str] | None = None):
    """Compose a packaged config outside a Hydra app (tests, notebooks, scripts)."""
    from hydra import compose as _compose, initialize_config_module
    from hydra.core.global_hydra import GlobalHydra

    register_resolvers()
    GlobalHydra.instance().clear()
    with initialize_config_module(config_module="wcrl.conf", version_base="1.3"):
        return _compose(config_name=config_name, overrides=list(overrides or []))


register_resolvers()


# ------------------------------------------------------------------------------ stored configs
#: the ``task`` group's sub-nodes that are not :class:`wcrl.tasks.navigation.TaskConfig` fields
#: (reward settings, and shared control's user model, prior, risk and observation)
TASK_SUBNODES = ("reward", "user_model", "prior", "risk", "observation")

_NESTED_TASK = re.compile(r"(?<![\w.])task\.task\.")


def lift_task_keys(cfg):
    """A config (DictConfig or plain mapping) in the current layout: ``task.task.<key>`` (the layout
    before 2027-01, still stored in older checkpoints and run folders) becomes ``task.<key>``, and
    every interpolation naming ``task.task.<key>`` (``${deg2rad:${task.task.overturn_deg}}`` of the
    sensor configs) is renamed to match. A config in the current layout comes back unchanged; a
    DictConfig comes back as a new DictConfig (struct flag off), a mapping as a new dict.

    The one place a stored config is upgraded: :func:`wcrl.eval.stored_config` (checkpoints),
    :func:`wcrl.envs.factory.make_base_env` and :mod:`wcrl.reproduce.runs` (run folders) call it."""
    from omegaconf import DictConfig

    is_cfg = isinstance(cfg, DictConfig)
    data = OmegaConf.to_container(cfg, resolve=False) if is_cfg else cfg
    if not isinstance(data, dict) or not _needs_lift(data):
        return cfg
    data = _rename_interpolations(data)
    task = dict(data.get("task") or {})
    inner = task.pop("task", None)
    if isinstance(inner, dict):
        for k, v in inner.items():
            task.setdefault(k, v)
    data = {**data, "task": task}
    if is_cfg:
        out = OmegaConf.create(data)
        OmegaConf.set_struct(out, False)
        return out
    return data


def _needs_lift(data) -> bool:
    task = data.get("task")
    if isinstance(task, dict) and isinstance(task.get("task"), dict):
        return True
    stack = [data]
    while stack:
        n = stack.pop()
        if isinstance(n, dict):
            stack.extend(n.values())
        elif isinstance(n, list):
            stack.extend(n)
        elif isinstance(n, str) and "${" in n and _NESTED_TASK.search(n):
            return True
    return False


def _rename_interpolations(n):
    if isinstance(n, dict):
        return {k: _rename_interpolations(v) for k, v in n.items()}
    if isinstance(n, list):
        return [_rename_interpolations(v) for v in n]
    if isinstance(n, str) and "${" in n:
        return _NESTED_TASK.sub("task.", n)
    return n
