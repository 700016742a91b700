"""The shared-control environment (Sec. 4.2, 4.3.3, 4.4), built from ``conf/task/shared_control.yaml``.

:func:`make_shared_control_env` (called by :func:`wcrl.envs.make_env` when
``task.reward.mode == "shared_control"``) stacks, on the wheelchair env::

    WheelchairEnv (raw keys, reward Eq. 4.13-4.14)
      -> AutonomousUser    user_observation, user_action_clean     (task.user_model)
      -> user noise model  user_action (the only command the agent sees)   (cfg.user, Algorithms 4-6)
      -> Risk / ZeroRisk   risk [r_v, r_w]                         (task.risk, Eq. 4.10-4.11)
      -> UserPrior         user_prior_loc, user_prior_scale        (task.prior, Eq. 4.1)
      -> ObservationAssembler  observation (17 values, no goal, no IMU)   (task.observation)
      [-> CatFrames when sensors.history > 1]

Seeds: TorchRL does not seed transforms (``TransformedEnv.set_seed`` seeds the base env only), so
the seeded transforms (the user's sampling and its noise) get seeds derived from the env seed with
:func:`derive_seed`: ``SeedSequence([seed, tag, ...])`` with tag 1 for the autonomous user and
``(2, user.seed)`` for the noise model: different for every env seed and from each other. The env is
a :class:`SharedControlEnv`, whose ``set_seed`` reseeds them the same way, so ``env.set_seed(s)``
replays the same episodes *and* the same user commands (``wcrl.train.evaluate_policy`` relies on it).

``user: null`` (``user=none``) raises ``ValueError``: shared control needs a simulated user. The
user configs carry two metadata keys, ``name`` and ``target_divergence`` (delta of Table 4.1, read
by the user-compliant loss), which are removed before the noise model is instantiated.
"""
from __future__ import annotations

from typing import Any, Mapping

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.data import Bounded, Composite
from torchrl.envs import CatFrames, Compose, TransformedEnv
from torchrl.envs.transforms import Transform

from .autonomous_user import AutonomousUser
from .risk import Risk
from .transforms import ObservationAssembler
from .users import UserPrior, command_shape

__all__ = ["SharedControlEnv", "make_shared_control_env", "user_passthrough_policy", "ZeroRisk", "derive_seed",
           "seed_transforms", "user_config", "USER_META_KEYS", "make_risk", "make_prior", "risk_options"]

USER_META_KEYS = ("name", "target_divergence")
AUTONOMOUS_USER_TAG = (1,)
NOISE_TAG = 2


def derive_seed(seed: int, *tags: int) -> int:
    """A 64-bit seed from ``seed`` and ``tags`` (``numpy.random.SeedSequence``): distinct streams
    for distinct tags, different for every seed."""
    entropy = [int(seed) & 0xFFFFFFFFFFFFFFFF] + [int(t) & 0xFFFFFFFFFFFFFFFF for t in tags]
    return int(np.random.SeedSequence(entropy).generate_state(1, np.uint64)[0])


def _transforms(t: Transform):
    if isinstance(t, Compose):
        for sub in t.transforms:
            yield from _transforms(sub)
    else:
        yield t


def seed_transforms(transform: Transform, seed: int | None) -> None:
    """Reseed every transform carrying a ``seed_tag`` with ``derive_seed(seed, *seed_tag)`` (a
    non-deterministic seed when ``seed`` is None)."""
    for t in _transforms(transform):
        tag = getattr(t, "seed_tag", None)
        if tag is not None:
            t.set_seed(None if seed is None else derive_seed(seed, *tag))


class SharedControlEnv(TransformedEnv):
    """A ``TransformedEnv`` whose ``set_seed`` also reseeds its seeded transforms (module docstring)."""

    def set_seed(self, seed: int | None = None, static_seed: bool = False) -> int | None:
        out = super().set_seed(seed, static_seed=static_seed)
        seed_transforms(self.transform, seed)
        return out


class ZeroRisk(Transform):
    """``risk`` = 0 (``task.risk.enabled: false``, the no-risk ablation of Fig. 4.7): the observation
    keeps its 17 values and the KL is never discounted (D'_KL = D_KL)."""

    def __init__(self, action_key: str = "user_action", out_key: str = "risk"):
        super().__init__(in_keys=[action_key], out_keys=[out_key])

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        u = next_tensordict.get(self.in_keys[0])
        next_tensordict.set(self.out_keys[0], torch.zeros_like(u, dtype=torch.float32))
        return next_tensordict

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        return self._call(tensordict_reset)

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        shape, device = command_shape(observation_spec, self.in_keys[0])
        observation_spec[self.out_keys[0]] = Bounded(0.0, 1.0, shape=shape, dtype=torch.float32, device=device)
        return observation_spec


class _Copy(nn.Module):
    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x.clone()


def user_passthrough_policy(user_key: str = "user_action", action_key: str = "action") -> TensorDictModule:
    """The "no assistance" condition (Table 4.2): the user drives alone, ``action = user_action``."""
    return TensorDictModule(_Copy(), in_keys=[user_key], out_keys=[action_key])


def user_config(cfg: Mapping) -> dict | None:
    """``cfg.user`` as a plain dict, or None for no user. ``user=none`` selected through the
    shared-control task's defaults arrives as ``{"user": None}`` (the group is placed at
    ``_global_.user``, so none.yaml's ``user: null`` nests): that is None too."""
    u = cfg.get("user")
    if isinstance(u, Mapping) and set(u) == {"user"}:
        u = u["user"]
    if u is None:
        return None
    if not isinstance(u, Mapping):
        raise ValueError(f"config user must be a mapping with _target_ (user=optimal|shaky|laggy|twitchy) or null, got {u!r}")
    return dict(u)


def make_user_noise(user_cfg: Mapping, env_seed: int) -> Transform:
    """The noise model of ``user_cfg`` (metadata keys stripped), seeded from the env seed."""
    u = {k: v for k, v in user_cfg.items() if k not in USER_META_KEYS}
    if "_target_" not in u:
        raise ValueError(f"config user needs a _target_ (e.g. wcrl.envs.users.LaggyUser), got keys {sorted(user_cfg)}")
    cfg_seed = int(u.pop("seed", 0) or 0)
    tag = (NOISE_TAG, cfg_seed)
    from wcrl.safe_config import instantiate

    from .users import discover

    discover()  # the registered users' classes are the allowed targets (wcrl.envs.users.register_user)
    noise = instantiate(u, where="user", seed=derive_seed(env_seed, *tag))  # allowlisted _target_ only
    if not hasattr(noise, "set_seed"):
        raise TypeError(f"user model {u['_target_']} has no set_seed: it must be a seeded transform")
    noise.seed_tag = tag
    return noise


def risk_options(task: Mapping) -> dict | None:
    """``Risk``'s keyword arguments from ``task.risk`` (None with ``enabled: false``). Keys the config
    lacks take ``Risk``'s defaults, which equal ``conf/task/shared_control.yaml``'s (tests/test_defaults.py)."""
    rk = dict(task.get("risk") or {})
    if not rk.get("enabled", True):
        return None
    kw: dict[str, Any] = {k: float(rk[k]) for k in ("min_safety_range", "side_deg", "horizon", "scale", "reach") if k in rk}
    for k in ("reverse", "mode"):
        if k in rk:
            kw[k] = str(rk[k])
    return kw


def make_risk(task: Mapping, layout, robot=None) -> Transform:
    """The risk transform of ``task.risk`` (Eq. 4.10-4.11, or ``mode: footprint``, which needs the
    ``robot``: its footprint and action scaling) over the sonar ``layout``; ``ZeroRisk`` with
    ``enabled: false`` (the no-risk ablation)."""
    kw = risk_options(task)
    if kw is None:
        return ZeroRisk()
    speeds = {} if robot is None else {"v_max": robot.max_linear_speed, "w_max": robot.max_angular_speed}
    return Risk(layout, robot=robot, **speeds, **kw)


def make_prior(task: Mapping) -> UserPrior:
    """The user prior of ``task.prior`` (Eq. 4.1); keys the config lacks take ``UserPrior``'s defaults."""
    pr = dict(task.get("prior") or {})
    return UserPrior(**{k: pr[k] for k in ("scale", "window", "min_scale") if k in pr})


def make_shared_control_env(cfg: Mapping, base, seed: int | None = None) -> SharedControlEnv:
    """The shared-control env over ``base`` (a :class:`WheelchairEnv`) from a plain config dict."""
    env_seed = int(cfg.get("seed", 0) if seed is None else seed)
    user_cfg = user_config(cfg)
    if user_cfg is None:
        raise ValueError("shared control needs a simulated user: user=optimal|shaky|laggy|twitchy")
    task = cfg.get("task", {}) or {}
    um = dict(task.get("user_model") or {})
    if not um.get("checkpoint"):
        raise ValueError("task.user_model.checkpoint is not set: the autonomous policy that simulates the user")
    if "sonar" not in base.sim.layouts:
        raise ValueError(f"shared control needs the sonar range sensors (sensors=sonar); this env has {sorted(base.sim.layouts)}")
    user = AutonomousUser(um["checkpoint"], deterministic=bool(um.get("deterministic", False)),
                          seed=derive_seed(env_seed, *AUTONOMOUS_USER_TAG))
    user.seed_tag = AUTONOMOUS_USER_TAG
    noise = make_user_noise(user_cfg, env_seed)
    risk = make_risk(task, base.sim.layouts["sonar"], base.sim.robot)
    prior = make_prior(task)
    entries = task.get("observation")
    if not entries:
        raise ValueError("config task.observation is empty: list the shared-control observation entries")
    transforms = [user, noise, risk, prior, ObservationAssembler(entries)]
    sensors = cfg.get("sensors", {}) or {}
    history = int(sensors.get("history", 1))
    if history < 1:
        raise ValueError(f"sensors.history must be >= 1, got {history}")
    if history > 1:
        transforms.append(CatFrames(N=history, dim=-1, in_keys=["observation"], out_keys=["observation"]))
    return SharedControlEnv(base, Compose(*transforms))


def make_person_shared_control_env(cfg: Mapping, base, command: Transform) -> SharedControlEnv:
    """The shared-control env with a person in the simulated user's place (issue 21).

    ``command`` (e.g. :class:`wcrl.envs.person.PersonCommand`) writes the person's ``user_action``
    where :func:`make_shared_control_env` puts the autonomous user and its noise model; the rest of
    the stack is the same: the risk (``task.risk``), the user prior (``task.prior``), the
    ``task.observation`` entries and, with ``sensors.history > 1``, ``CatFrames``. So an assistive
    model trained with ``cfg`` (its checkpoint's config) sees what it saw in training.
    """
    if command is None or not isinstance(command, Transform):
        raise TypeError(f"command must be a Transform that writes user_action, got {type(command).__name__}")
    if "sonar" not in base.sim.layouts:
        raise ValueError(f"shared control needs the sonar range sensors (sensors=sonar); this env has {sorted(base.sim.layouts)}")
    task = cfg.get("task", {}) or {}
    risk = make_risk(task, base.sim.layouts["sonar"], base.sim.robot)
    entries = task.get("observation")
    if not entries:
        raise ValueError("config task.observation is empty: list the shared-control observation entries")
    transforms = [command, risk, make_prior(task), ObservationAssembler(entries)]
    history = int((cfg.get("sensors", {}) or {}).get("history", 1))
    if history < 1:
        raise ValueError(f"sensors.history must be >= 1, got {history}")
    if history > 1:
        transforms.append(CatFrames(N=history, dim=-1, in_keys=["observation"], out_keys=["observation"]))
    return SharedControlEnv(base, Compose(*transforms))
