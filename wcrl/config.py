"""Hydra/OmegaConf glue: custom resolvers and composing the packaged configs from Python."""
from __future__ import annotations

import math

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
