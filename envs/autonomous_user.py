"""The simulated user's clean command: a frozen autonomous policy (Sec. 4.2, docs/thesis_notes.md §4).

:class:`AutonomousUser` loads a trained autonomous SAC policy from a ``wcrl.train`` checkpoint
(``policies/generalist/policy.pt`` by default in ``conf/task/shared_control.yaml``) and, every step
and at reset, writes

* ``user_observation`` [..., n] in [0, 1]: the user's own goal-aware observation (the autonomous
  agent's 16 values of Sec. 3.4.1), assembled from the raw env keys with the ``sensors.observation``
  entries stored in the checkpoint's config (so it is normalised exactly as in training);
* ``user_action_clean`` [..., 2] in [-1, 1]: the policy's command for it.

The thesis's user is the *stochastic* policy: ``a = tanh(loc + scale * eps)``, ``eps ~ N(0, I)``
drawn from the transform's own ``torch.Generator`` (seeded like the noise models of
:mod:`wcrl.envs.users`: ``set_seed``; :func:`wcrl.envs.factory.make_env` derives the seed from the
env seed). ``deterministic=True`` gives ``tanh(loc)``, the policy's deterministic action (TorchRL's
``TanhNormal.deterministic_sample`` for the [-1, 1] action spec). The user observation and the clean
command are for the simulated user only: the shared-control agent never observes them (its
observation is assembled from ``user_action``, the noisy command, see ``conf/task/shared_control.yaml``).

Frozen: the actor is kept outside the module tree (a plain attribute, not a registered submodule),
its parameters have ``requires_grad=False`` and it runs under ``torch.no_grad()``, so the user's
weights never appear in ``env.parameters()`` / ``state_dict()`` or in a loss's parameter groups.

Batches: works unbatched and natively batched (any leading batch shape); partial resets (TorchRL's
``"_reset"`` mask): the envs being reset get a fresh command, the others re-emit their last one.

Only checkpoints trained with ``sensors.history = 1`` are supported (a stacked-frame user would need
its own frame buffer); others raise ``ValueError``.
"""
from __future__ import annotations

import os

import torch
from tensordict import TensorDictBase
from torchrl.data import Bounded, Composite

from wcrl.eval.checkpoints import project_root, resolve_checkpoint_path  # the one resolution path; importable from here too
from wcrl.tasks.navigation import check_removed_action_repeat

from .transforms import ObservationAssembler
from .users import _SeededTransform, _check_finite, reset_mask

__all__ = ["AutonomousUser", "resolve_checkpoint_path", "project_root"]


class AutonomousUser(_SeededTransform):
    """Write ``user_observation`` and the clean user command ``user_action_clean`` (see module doc).

    Args:
        checkpoint: path to a ``wcrl.train`` SAC checkpoint (``policy.pt`` / ``best.pt`` / ``last.pt``),
            resolved by :func:`resolve_checkpoint_path`.
        deterministic: ``False`` (default, the thesis's user): sample the tanh-Gaussian policy;
            ``True``: its deterministic action ``tanh(loc)``.
        seed: seed of the sampling generator (``set_seed`` reseeds).
        obs_key, out_key: the keys written (user observation, clean command).
    """

    def __init__(self, checkpoint: str | os.PathLike, deterministic: bool = False, seed: int | None = 0,
                 obs_key: str = "user_observation", out_key: str = "user_action_clean"):
        from omegaconf import OmegaConf

        from wcrl.eval.checkpoints import load_actor, open_checkpoint

        stored = open_checkpoint(checkpoint, "user-model checkpoint", keys=("config", "loss"))  # sealed, data never code
        path, cfg = stored.path, stored.cfg
        sensors = OmegaConf.to_container(cfg.sensors, resolve=True) if "sensors" in cfg else {}
        entries = sensors.get("observation")
        if not entries:
            raise ValueError(f"user-model checkpoint {str(path)!r}: its config has no sensors.observation")
        history = int(sensors.get("history", 1))
        if history != 1:
            raise ValueError(f"user-model checkpoint {str(path)!r} was trained with sensors.history={history}; "
                             "AutonomousUser supports history 1 only")
        actor, obs_dim = load_actor(stored)
        check_removed_action_repeat(cfg.get("task"), f"user-model checkpoint {str(path)!r}")  # 5 Hz users: removed
        super().__init__(in_keys=[], out_keys=[obs_key, out_key], seed=seed)
        # not registered: the frozen weights stay out of parameters(), state_dict() and any loss
        object.__setattr__(self, "_net", actor.module[0].module)  # obs -> (loc, scale)
        # the assembler only holds normalisation buffers; kept out of the module tree as well
        object.__setattr__(self, "_assembler", ObservationAssembler(entries, out_key=obs_key))
        self.checkpoint = str(path)
        self.deterministic = bool(deterministic)
        self.obs_dim = obs_dim
        self._prev: torch.Tensor | None = None

    # ------------------------------------------------------------------ helpers
    def _ensure_built(self, spec: Composite | None = None) -> None:
        a = self._assembler
        if a._sizes is not None:
            return
        if spec is None:
            parent = self.parent
            if parent is None:
                raise RuntimeError("AutonomousUser must be attached to an env (TransformedEnv)")
            spec = parent.observation_spec
        try:
            a._build(spec)
        except KeyError as exc:
            raise KeyError(f"user-model checkpoint {self.checkpoint!r} observes a key this env lacks "
                           f"(the user needs the sensors it was trained with): {exc.args[0]}") from exc
        if a.size != self.obs_dim:
            raise ValueError(f"user-model checkpoint {self.checkpoint!r}: its observation entries give {a.size} "
                             f"values from this env, its actor expects {self.obs_dim}")

    def user_observation(self, td: TensorDictBase) -> torch.Tensor:
        self._ensure_built()
        return self._assembler._assemble(td)

    def command(self, obs: torch.Tensor, deterministic: bool | None = None) -> torch.Tensor:
        """The user's command for the normalised user observation ``obs`` [..., n]."""
        det = self.deterministic if deterministic is None else bool(deterministic)
        with torch.no_grad():
            p = next(self._net.parameters())
            loc, scale = self._net(obs.to(device=p.device, dtype=p.dtype))
            if not det:
                eps = torch.randn(loc.shape, generator=self._gen_for(loc.device), device=loc.device, dtype=loc.dtype)
                loc = loc + scale * eps
            a = torch.tanh(loc).clamp(-1.0, 1.0)
        _check_finite(a, self.out_keys[1])
        return a.to(obs.device)

    # ------------------------------------------------------------------ transform
    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        obs = self.user_observation(next_tensordict)
        a = self.command(obs)
        self._prev = a.clone()
        next_tensordict.set(self.out_keys[0], obs)
        next_tensordict.set(self.out_keys[1], a)
        return next_tensordict

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        obs = self.user_observation(tensordict_reset)
        a = self.command(obs)
        mask = reset_mask(tensordict, a.shape[:-1], a.device)
        prev = self._prev
        if prev is not None and prev.shape == a.shape and prev.device == a.device:
            a = torch.where(mask.unsqueeze(-1), a, prev)  # envs not reset keep their command
        self._prev = a.clone()
        tensordict_reset.set(self.out_keys[0], obs)
        tensordict_reset.set(self.out_keys[1], a)
        return tensordict_reset

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        self._ensure_built(observation_spec)
        shape = (*observation_spec.shape, self.obs_dim)
        dev = observation_spec.device
        observation_spec[self.out_keys[0]] = Bounded(0.0, 1.0, shape=shape, dtype=torch.float32, device=dev)
        observation_spec[self.out_keys[1]] = Bounded(-1.0, 1.0, shape=(*observation_spec.shape, 2), dtype=torch.float32, device=dev)
        return observation_spec

    def extra_repr(self) -> str:
        return f"checkpoint={self.checkpoint!r}, deterministic={self.deterministic}, seed={self.seed}"
