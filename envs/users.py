"""Simulated disabled users (Sec. 4.2.1, Algorithms 4-6) and the user-intent prior (Eq. 4.1).

The transforms sit in a ``TransformedEnv`` after the transform that writes the clean user command
(the autonomous policy's action) under ``user_action_clean`` [..., 2] in [-1, 1]. Each noise model
reads that key and writes the corrupted command ``user_action`` [..., 2] in [-1, 1], the only
command the shared-control system sees (docs/thesis_notes.md §4):

* :class:`OptimalUser` - no noise (``user_action = user_action_clean``).
* :class:`LaggyUser` (Algorithm 4) - with probability ``p`` repeat the previous *corrupted* action
  (docs/thesis_notes.md §4; Algorithm 4 prints u^h_{t-1}, but "repeat the previous action" and the geometric
  hold times of the text need the previously *emitted* action), else pass the clean one.
* :class:`ShakyUser` (Algorithm 5) - add N(0, sigma^2) per dimension, clip to [-1, 1].
* :class:`TwitchyUser` (Algorithm 6) - with probability ``p`` replace the command by a uniform
  random action in [-1, 1]^2.

Batches: every env of a batch [N] (any leading batch shape) draws independently; the state (the
laggy memory, the last emitted command) is kept per env.

Resets: in ``_reset`` (TorchRL partial resets via the ``"_reset"`` mask) the envs being reset get a
fresh command computed from the fresh clean command; the laggy memory of those envs is replaced by
the fresh clean command (so the first command of an episode is never a stale one from the previous
episode); the envs *not* being reset keep their memory and re-emit their last command unchanged (TorchRL
discards their reset values anyway).

Seeding: each transform owns a ``torch.Generator`` seeded from its ``seed`` argument. In TorchRL
0.14 ``TransformedEnv.set_seed`` only seeds the base env (``TransformedEnv._set_seed`` is a no-op
and transforms have no seeding hook), so the env's seed does not reach the transforms: call
``transform.set_seed(seed)`` (alias ``_set_seed``) explicitly, e.g. with the seed returned by
``env.set_seed(seed)``. The same seed gives the same sequence of draws.

Extending (docs/extending.md): a new simulated user subclasses :class:`SimulatedUser` (the public
base: implement ``corrupt(clean, prev)``), registers itself with :func:`register_user` and gets a
``conf/user/<name>.yaml`` (its ``_target_``, parameters, ``name`` and ``target_divergence``). Project
users live in ``envs/user_models/`` (one module per user, imported by :func:`discover`); the
registry (:func:`available_users`, :func:`load_user`) is what ``wcrl.evaluate_shared``, the
showcase and the config checks list, so no list of users needs editing.
"""
from __future__ import annotations

from typing import Mapping, Sequence

import torch
from tensordict import TensorDictBase
from torchrl.data import Bounded, Composite, Unbounded
from torchrl.envs.transforms import Transform

__all__ = ["SimulatedUser", "OptimalUser", "LaggyUser", "ShakyUser", "TwitchyUser", "UserPrior", "reset_mask",
           "register_user", "available_users", "load_user", "user_class", "discover"]


def reset_mask(tensordict: TensorDictBase | None, batch_shape: torch.Size, device) -> torch.Tensor:
    """The envs being reset, as a bool tensor of ``batch_shape`` (all True without a ``"_reset"``)."""
    if tensordict is not None and "_reset" in tensordict.keys():
        r = tensordict.get("_reset").to(device=device, dtype=torch.bool)
        if len(batch_shape) == 0:
            return r.reshape(-1).any()
        return r.reshape(*batch_shape, -1).any(-1)
    return torch.ones(batch_shape, dtype=torch.bool, device=device)


def _check_finite(x: torch.Tensor, key) -> None:
    if not torch.isfinite(x).all():
        raise ValueError(f"non-finite (NaN/inf) values in {key!r}")



def command_shape(observation_spec: Composite, key) -> tuple:
    """(shape, device) of a 2-value command entry: that of ``key`` when the spec has it, else
    the spec's batch shape + (2,) (the key is written by a transform later in the stack)."""
    if key in observation_spec.keys():
        ref = observation_spec[key]
        return ref.shape, ref.device
    return (*observation_spec.shape, 2), observation_spec.device

class _SeededTransform(Transform):
    """A transform owning a ``torch.Generator`` (see the module docstring for seeding)."""

    def __init__(self, in_keys, out_keys, seed: int | None = 0):
        super().__init__(in_keys=in_keys, out_keys=out_keys)
        self.generator = torch.Generator()
        self.set_seed(seed)

    def set_seed(self, seed: int | None) -> int:
        """Reseed the generator (``None``: a non-deterministic seed). Returns the seed used."""
        seed = int(torch.seed() if seed is None else seed)
        self.seed = seed
        self.generator.manual_seed(seed)
        return seed

    def _set_seed(self, seed: int | None) -> None:
        self.set_seed(seed)

    def _gen_for(self, device: torch.device) -> torch.Generator:
        if device.type != self.generator.device.type:
            g = torch.Generator(device=device)
            g.manual_seed(self.seed)
            self.generator = g
        return self.generator


class SimulatedUser(_SeededTransform):
    """The base of every simulated user: ``user_action = corrupt(user_action_clean, previous user_action)``.

    A subclass implements :meth:`corrupt` (batched: any leading batch shape, one row per env; draw
    random numbers from :meth:`rand` / :attr:`generator` only, so the seed replays the user) and
    takes ``seed``, ``in_key`` and ``out_key`` keyword arguments through to this constructor. The
    base keeps the last emitted command per env, clips to [-1, 1], handles (partial) resets (the
    envs being reset start from their fresh clean command) and declares the output spec.
    Register the class with :func:`register_user` and give it a ``conf/user/<name>.yaml``.
    """

    def __init__(self, seed: int | None = 0, in_key: str = "user_action_clean", out_key: str = "user_action"):
        super().__init__(in_keys=[in_key], out_keys=[out_key], seed=seed)
        self._prev: torch.Tensor | None = None  # last emitted command, per env

    def corrupt(self, clean: torch.Tensor, prev: torch.Tensor) -> torch.Tensor:
        """The command sent for the clean (intended) command ``clean`` [..., 2] given the previously
        emitted one ``prev`` [..., 2] (both in [-1, 1]; the result is clipped to it)."""
        raise NotImplementedError

    def _corrupt(self, clean: torch.Tensor, prev: torch.Tensor) -> torch.Tensor:
        return self.corrupt(clean, prev)

    def rand(self, shape, device=None) -> torch.Tensor:
        """Uniform [0, 1) draws from the user's own generator."""
        return self._rand(shape, device if device is not None else self.generator.device)

    def _clean(self, td: TensorDictBase) -> torch.Tensor:
        key = self.in_keys[0]
        if key not in td.keys():
            raise KeyError(f"{type(self).__name__} needs {key!r} (the clean user command) in the tensordict")
        clean = td.get(key)
        if clean.shape[-1] != 2:
            raise ValueError(f"{key!r} must have 2 values (v, w), got shape {tuple(clean.shape)}")
        _check_finite(clean, key)
        return clean.clamp(-1.0, 1.0)

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        clean = self._clean(next_tensordict)
        prev = self._prev
        if prev is None or prev.shape != clean.shape or prev.device != clean.device:
            prev = clean  # no memory yet (first step without a reset)
        out = self.corrupt(clean, prev).clamp(-1.0, 1.0).to(clean.dtype)
        self._prev = out.detach().clone()
        next_tensordict.set(self.out_keys[0], out)
        return next_tensordict

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        clean = self._clean(tensordict_reset)
        mask = reset_mask(tensordict, clean.shape[:-1], clean.device)
        prev = self._prev
        if prev is None or prev.shape != clean.shape or prev.device != clean.device:
            prev, mask = clean, torch.ones_like(mask)  # no memory: everything starts fresh
        # envs being reset: memory := fresh clean command, then one corrupted draw from it
        fresh = self.corrupt(clean, clean).clamp(-1.0, 1.0).to(clean.dtype)
        out = torch.where(mask.unsqueeze(-1), fresh, prev)
        self._prev = out.detach().clone()
        tensordict_reset.set(self.out_keys[0], out)
        return tensordict_reset

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        shape, device = command_shape(observation_spec, self.in_keys[0])
        observation_spec[self.out_keys[0]] = Bounded(-1.0, 1.0, shape=shape, dtype=torch.float32, device=device)
        return observation_spec

    def _rand(self, shape, device) -> torch.Tensor:
        return torch.rand(shape, generator=self._gen_for(device), device=device)


class OptimalUser(SimulatedUser):
    """The noise-free user: ``user_action = user_action_clean`` (clipped to [-1, 1])."""

    def __init__(self, seed: int | None = 0, in_key: str = "user_action_clean", out_key: str = "user_action"):
        super().__init__(seed=seed, in_key=in_key, out_key=out_key)

    def corrupt(self, clean, prev):
        return clean


def _prob(p: float, name: str) -> float:
    p = float(p)
    if not 0.0 <= p <= 1.0:
        raise ValueError(f"{name} must be in [0, 1], got {p}")
    return p


class LaggyUser(SimulatedUser):
    """Algorithm 4: with probability ``p`` (one draw per env and step) repeat the previous emitted
    command, else emit the clean one. Thesis value p = 0.55 (``conf/user/laggy.yaml``)."""

    def __init__(self, p: float = 0.55, seed: int | None = 0, in_key: str = "user_action_clean", out_key: str = "user_action"):
        super().__init__(seed=seed, in_key=in_key, out_key=out_key)
        self.p = _prob(p, "LaggyUser p")

    def corrupt(self, clean, prev):
        repeat = self._rand(clean.shape[:-1], clean.device) < self.p
        return torch.where(repeat.unsqueeze(-1), prev, clean)


class ShakyUser(SimulatedUser):
    """Algorithm 5: add N(0, sigma^2) independently to v and w, clip to [-1, 1]. Thesis value
    sigma = 0.6 (``conf/user/shaky.yaml``)."""

    def __init__(self, sigma: float = 0.6, seed: int | None = 0, in_key: str = "user_action_clean", out_key: str = "user_action"):
        super().__init__(seed=seed, in_key=in_key, out_key=out_key)
        if not float(sigma) >= 0.0:
            raise ValueError(f"ShakyUser sigma must be >= 0, got {sigma}")
        self.sigma = float(sigma)

    def corrupt(self, clean, prev):
        noise = torch.randn(clean.shape, generator=self._gen_for(clean.device), device=clean.device, dtype=clean.dtype)
        return (clean + self.sigma * noise).clamp(-1.0, 1.0)


class TwitchyUser(SimulatedUser):
    """Algorithm 6: with probability ``p`` (one draw per env and step) replace the command by a
    uniform random action in [-1, 1]^2. Thesis value p = 0.45 (``conf/user/twitchy.yaml``)."""

    def __init__(self, p: float = 0.45, seed: int | None = 0, in_key: str = "user_action_clean", out_key: str = "user_action"):
        super().__init__(seed=seed, in_key=in_key, out_key=out_key)
        self.p = _prob(p, "TwitchyUser p")

    def corrupt(self, clean, prev):
        twitch = self._rand(clean.shape[:-1], clean.device) < self.p
        rand = self._rand(clean.shape, clean.device).to(clean.dtype) * 2.0 - 1.0
        return torch.where(twitch.unsqueeze(-1), rand, clean)


_UserNoise = SimulatedUser  # the former private name (kept for imports of it)

_REGISTRY: dict[str, tuple[type, dict | None]] = {}  # name -> (class, config used when there is no YAML)


def register_user(name: str, cls: type | None = None, *, config: Mapping | None = None):
    """Register the simulated user ``name`` (a :class:`SimulatedUser` subclass); usable as a decorator
    (``@register_user("clumsy")``). Registering allows the class as a config ``_target_``
    (:func:`wcrl.safe_config.register_target`: a config names only registered code). ``config``: the
    user's settings when there is no ``conf/user/<name>.yaml`` (its ``_target_`` is added), for a user
    defined in code only (a test, a notebook); with the YAML, the YAML wins."""

    def add(c: type) -> type:
        if not (isinstance(c, type) and issubclass(c, SimulatedUser)):
            raise TypeError(f"register_user({name!r}): {c!r} is not a SimulatedUser subclass")
        if not isinstance(name, str) or not name or name == "none":
            raise ValueError(f"register_user: bad user name {name!r}")
        from wcrl.safe_config import register_target

        target = f"{c.__module__}.{c.__qualname__}"
        register_target(target)
        _REGISTRY[name] = (c, None if config is None else {"name": name, **dict(config), "_target_": target})
        return c

    return add if cls is None else add(cls)


def _conf_users() -> dict:
    from pathlib import Path

    import wcrl.conf

    folder = Path(wcrl.conf.__file__).parent / "user"
    return {p.stem: p for p in sorted(folder.glob("*.yaml")) if p.stem != "none"}


_DISCOVERED = False


def discover() -> None:
    """Import every module of ``wcrl.envs.user_models`` (``envs/user_models/``: one file per project
    user, each registering itself). Code shipped with the package, never a name read from a config."""
    global _DISCOVERED
    if _DISCOVERED:
        return
    _DISCOVERED = True
    import importlib
    import pkgutil

    from . import head_user  # noqa: F401  (registers head_control)
    from . import user_models

    for m in pkgutil.iter_modules(user_models.__path__):
        importlib.import_module(f"{user_models.__name__}.{m.name}")


def available_users() -> list[str]:
    """The names of every simulated user: ``conf/user/*.yaml`` (but ``none``) and the registered ones."""
    discover()
    return sorted(set(_conf_users()) | set(_REGISTRY))


def load_user(name: str):
    """The config of the simulated user ``name`` (a DictConfig: ``_target_``, its parameters, ``name``,
    ``target_divergence``): ``conf/user/<name>.yaml``, else the ``config`` it was registered with."""
    from omegaconf import OmegaConf

    discover()
    known = available_users()
    if name == "none":
        raise ValueError(f"unknown simulated user 'none': shared control needs a user ({'|'.join(known)})")
    path = _conf_users().get(name)
    if path is not None:
        return OmegaConf.load(path)
    entry = _REGISTRY.get(name)
    if entry is None or entry[1] is None:
        raise ValueError(f"unknown simulated user {name!r}; expected one of {known}"
                         + ("" if entry is None else f" ({name!r} is registered without a config: add conf/user/{name}.yaml)"))
    return OmegaConf.create(entry[1])


def user_class(name: str) -> type:
    """The registered class of the simulated user ``name``."""
    discover()
    if name not in _REGISTRY:
        raise ValueError(f"simulated user {name!r} is not registered; registered: {sorted(_REGISTRY)}")
    return _REGISTRY[name][0]


for _name, _cls in (("optimal", OptimalUser), ("laggy", LaggyUser), ("shaky", ShakyUser), ("twitchy", TwitchyUser)):
    register_user(_name, _cls)


class UserPrior(Transform):
    """The user-intent prior (Eq. 4.1): a diagonal Gaussian over the action space.

    Fixed (default, ``window=None``, the thesis's choice): ``user_prior_loc`` = the noisy command
    ``user_action`` and ``user_prior_scale`` = ``scale`` (a scalar or one std per dimension).

    Window variant (``window=n``, Sec. 4.2.2's alternative, unweighted): loc and scale are the mean
    and (population) std of the last ``n`` commands of each env, the scale floored at ``min_scale``;
    while an env has fewer than 2 commands in its window the scale is the configured ``scale``. At a
    reset the window of the envs being reset is cleared and restarted with their fresh command.
    """

    def __init__(
        self,
        scale: float | Sequence[float] = 0.3,
        window: int | None = None,
        min_scale: float = 0.05,
        in_key: str = "user_action",
        loc_key: str = "user_prior_loc",
        scale_key: str = "user_prior_scale",
    ):
        super().__init__(in_keys=[in_key], out_keys=[loc_key, scale_key])
        s = torch.as_tensor(scale, dtype=torch.float32).reshape(-1)
        if s.numel() not in (1, 2) or not bool((s > 0).all()):
            raise ValueError(f"UserPrior scale must be one or two positive stds, got {scale}")
        if window is not None and int(window) < 1:
            raise ValueError(f"UserPrior window must be >= 1 or None, got {window}")
        if not float(min_scale) > 0:
            raise ValueError(f"UserPrior min_scale must be > 0, got {min_scale}")
        self.register_buffer("_scale", s.expand(2).clone())
        self.window = None if window is None else int(window)
        self.min_scale = float(min_scale)
        self._buf: torch.Tensor | None = None  # (*batch, window, 2), newest last
        self._count: torch.Tensor | None = None  # (*batch,) commands in the window

    def _cmd(self, td: TensorDictBase) -> torch.Tensor:
        key = self.in_keys[0]
        if key not in td.keys():
            raise KeyError(f"UserPrior needs {key!r} (the noisy user command) in the tensordict")
        u = td.get(key)
        _check_finite(u, key)
        return u

    def _write(self, td: TensorDictBase, u: torch.Tensor, mask: torch.Tensor | None) -> TensorDictBase:
        scale = self._scale.to(device=u.device, dtype=u.dtype).expand_as(u)
        if self.window is None:
            loc = u
        else:
            b = u.shape[:-1]
            fresh = self._buf is None or self._buf.shape[:-2] != b or self._buf.device != u.device
            if fresh:
                self._buf = torch.zeros(*b, self.window, 2, dtype=u.dtype, device=u.device)
                self._count = torch.zeros(b, dtype=torch.long, device=u.device)
                mask = None
            if mask is not None:  # reset: clear the window of the masked envs
                self._count = torch.where(mask, torch.zeros_like(self._count), self._count)
            self._buf = torch.cat([self._buf[..., 1:, :], u.detach().unsqueeze(-2)], -2)
            self._count = (self._count + 1).clamp(max=self.window)
            n = self._count
            valid = (torch.arange(self.window, device=u.device) >= self.window - n.unsqueeze(-1)).unsqueeze(-1).to(u.dtype)
            nf = n.unsqueeze(-1).to(u.dtype)
            loc = (self._buf * valid).sum(-2) / nf
            var = (((self._buf - loc.unsqueeze(-2)) ** 2) * valid).sum(-2) / nf
            fitted = var.sqrt().clamp_min(self.min_scale)
            scale = torch.where((n >= 2).unsqueeze(-1), fitted, scale)
        td.set(self.out_keys[0], loc)
        td.set(self.out_keys[1], scale.contiguous())
        return td

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        return self._write(next_tensordict, self._cmd(next_tensordict), None)

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        u = self._cmd(tensordict_reset)
        mask = reset_mask(tensordict, u.shape[:-1], u.device)
        if self.window is not None and self._buf is not None and self._buf.shape[:-2] == u.shape[:-1]:
            # envs not being reset must keep their window untouched: undo their push afterwards
            old_buf, old_count = self._buf.clone(), self._count.clone()
            self._write(tensordict_reset, u, mask)
            keep = ~mask
            self._buf = torch.where(keep[..., None, None], old_buf, self._buf)
            self._count = torch.where(keep, old_count, self._count)
            return tensordict_reset
        return self._write(tensordict_reset, u, mask)

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        shape, device = command_shape(observation_spec, self.in_keys[0])
        observation_spec[self.out_keys[0]] = Bounded(-1.0, 1.0, shape=shape, dtype=torch.float32, device=device)
        observation_spec[self.out_keys[1]] = Unbounded(shape=shape, dtype=torch.float32, device=device)
        return observation_spec
