"""From a checkpoint file to a policy: the one loading path of every evaluator (and of the user model).

* :func:`resolve_checkpoint_path`: the file a (relative) checkpoint path names: the working directory,
  Hydra's original working directory, the project root, in that order;
* :func:`open_checkpoint` -> :class:`StoredPolicy`: the sealed checkpoint read by
  :func:`wcrl.checkpoint.load_checkpoint` (SHA-256, ``weights_only``) and its stored training config
  parsed by :func:`wcrl.safe_config.config_from_text` (data, never code: allowlisted ``_target_`` and
  builders only), then brought to the current layout by :func:`wcrl.config.lift_task_keys`
  (``task.task.*`` of older checkpoints -> ``task.*``);
* :func:`load_policy` -> ``(env, policy, cfg)``: the env rebuilt from that config as in training
  (:func:`wcrl.envs.factory.make_train_env`, so the observation is assembled exactly as the policy
  saw it), the algo's modules from its registered builder, the weights loaded by name and shape
  (:func:`wcrl.checkpoint.load_module_state`); the evaluation policy, in eval mode;
* :func:`load_actor`: the SAC actor alone, without an env (the simulated user's intent model).
"""
from __future__ import annotations

import copy
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

from omegaconf import DictConfig, OmegaConf

__all__ = ["StoredPolicy", "resolve_checkpoint_path", "project_root", "open_checkpoint", "stored_config", "load_policy",
           "load_actor"]


def project_root() -> Path:
    """The folder holding the ``wcrl`` package (the repository root of a source checkout)."""
    import wcrl

    return Path(wcrl.__file__).resolve().parent.parent


def resolve_checkpoint_path(path: str | os.PathLike, what: str = "user-model checkpoint") -> Path:
    """An existing file for ``path``: absolute paths as given; relative ones are tried against the
    current directory, Hydra's original working directory (when a Hydra job runs) and the project
    root (:func:`project_root`), in that order. Raises ``CheckpointError`` naming the path and the
    places tried."""
    from wcrl.checkpoint import CheckpointError

    p = Path(os.path.expanduser(str(path)))

    def _dir(c: Path):
        if c.is_dir():
            hint = [q.name for q in sorted(c.glob("*.pt"))[:3]]
            raise CheckpointError(f"{what} {str(c)!r} is a directory, not a checkpoint file"
                                  + (f" (it holds {hint})" if hint else ""))

    if p.is_absolute():
        _dir(p)
        if not p.is_file():
            raise CheckpointError(f"{what} {str(p)!r} does not exist")
        return p
    bases = [Path.cwd()]
    try:
        from hydra.core.hydra_config import HydraConfig

        if HydraConfig.initialized():
            from hydra.utils import get_original_cwd

            bases.append(Path(get_original_cwd()))
    except Exception:  # pragma: no cover - Hydra missing or not running a job
        pass
    bases.append(project_root())
    tried = []
    for b in bases:
        c = (b / p).resolve()
        _dir(c)
        if c.is_file():
            return c
        if str(c) not in tried:
            tried.append(str(c))
    raise CheckpointError(f"{what} {str(path)!r} not found (tried {tried})")


@dataclass
class StoredPolicy:
    """A checkpoint as read by :func:`open_checkpoint`."""

    path: Path  # the file read
    ckpt: dict  # its verified payload
    cfg: DictConfig  # its training config, allowlist-checked, in the current layout (struct off)
    what: str  # how errors name it ("checkpoint", "assistive-model checkpoint", ...)

    @property
    def source(self) -> str:
        return f"{self.what} {str(self.path)!r}"


def open_checkpoint(checkpoint: str | os.PathLike, what: str = "checkpoint", keys=None, name: str | None = None) -> StoredPolicy:
    """Read ``checkpoint`` (see the module docstring); ``keys``: the entries it must hold (default
    :data:`wcrl.checkpoint.POLICY_KEYS`: config, loss, algo); ``name``: how messages print the path
    (default: the path as given)."""
    from wcrl.checkpoint import POLICY_KEYS, load_checkpoint
    from wcrl.config import lift_task_keys, register_resolvers
    from wcrl.safe_config import config_from_text

    path = resolve_checkpoint_path(checkpoint, what)
    shown = str(checkpoint) if name is None else name
    ckpt = load_checkpoint(path, POLICY_KEYS if keys is None else keys, what=what)
    register_resolvers()
    cfg = config_from_text(ckpt["config"], f"{what} {shown!r}")  # data, never code: allowlisted _target_ / builder only
    cfg = lift_task_keys(cfg)
    OmegaConf.set_struct(cfg, False)
    return StoredPolicy(path, ckpt, cfg, what)


def stored_config(checkpoint: str | os.PathLike, what: str = "checkpoint") -> DictConfig:
    """The training config stored in ``checkpoint`` (verified, allowlist-checked, current layout), nothing built."""
    return open_checkpoint(checkpoint, what).cfg


def _set_task(cfg: DictConfig, overrides: Mapping[str, Any] | None) -> None:
    for k, v in (overrides or {}).items():
        cfg.task[k] = v


def load_policy(checkpoint: str | os.PathLike | StoredPolicy, world: DictConfig | Mapping | None = None,
                task_overrides: Mapping[str, Any] | None = None, num_envs: int | None = None, *, seed: int | None = None,
                what: str = "checkpoint", require_mode: str | None = None,
                configure: Callable[[DictConfig], None] | None = None):
    """``(env, policy, cfg)`` for ``checkpoint`` (a path or an opened :class:`StoredPolicy`).

    ``cfg`` is the stored training config with, in this order: ``world`` in place of the training
    world (any world: by name or ``world.file=<path>``; the training world mix ``train.worlds`` is
    dropped), ``task_overrides`` set on ``task.*`` (e.g. ``{"reset_mode": "eval"}``) and whatever
    ``configure(cfg)`` changes (the shared-control evaluation puts its user there). ``require_mode``:
    refuse a checkpoint whose ``task.reward.mode`` differs (ValueError). The env is
    :func:`~wcrl.envs.factory.make_train_env` of that config with ``num_envs`` chairs (None:
    unbatched) and ``seed`` (None: the stored ``seed``); the policy is the algo's evaluation policy
    with the checkpoint's weights, in eval mode. Closing the env is the caller's."""
    env, parts, cfg = load_parts(checkpoint, world, task_overrides, num_envs, seed=seed, what=what,
                                 require_mode=require_mode, configure=configure)
    return env, parts.eval_policy, cfg


def load_parts(checkpoint: str | os.PathLike | StoredPolicy, world: DictConfig | Mapping | None = None,
               task_overrides: Mapping[str, Any] | None = None, num_envs: int | None = None, *, seed: int | None = None,
               what: str = "checkpoint", require_mode: str | None = None,
               configure: Callable[[DictConfig], None] | None = None):
    """``(env, parts, cfg)``: what :func:`load_policy` builds, with the algo's whole
    :class:`~wcrl.algos.AlgoParts` (the loss holds the critic: ``python -m wcrl.reproduce value_map``);
    ``parts.eval_policy`` is in eval mode. Same arguments as :func:`load_policy`."""
    from wcrl.checkpoint import load_module_state
    from wcrl.envs.factory import make_train_env
    from wcrl.safe_config import get_builder

    stored = checkpoint if isinstance(checkpoint, StoredPolicy) else open_checkpoint(checkpoint, what)
    cfg = copy.deepcopy(stored.cfg)  # the stored config stays as read
    OmegaConf.set_struct(cfg, False)
    if require_mode is not None:
        mode = OmegaConf.select(cfg, "task.reward.mode")
        if mode != require_mode:
            raise ValueError(f"{checkpoint if not isinstance(checkpoint, StoredPolicy) else stored.path}: not a "
                             f"{require_mode.replace('_', '-')} model (its task is {mode!r})")
    if world is not None:
        cfg.world = world
    if OmegaConf.select(cfg, "train.worlds") is not None:
        cfg.train.worlds = None  # evaluation runs in the given world only
    _set_task(cfg, task_overrides)
    if configure is not None:
        configure(cfg)
    builder = get_builder(cfg.algo.builder)
    env = make_train_env(cfg, num_envs, int(cfg.seed) if seed is None else int(seed))
    try:
        parts = builder(cfg.algo, env)
        load_module_state(parts.loss, stored.ckpt["loss"], stored.path)
    except BaseException:
        env.close()
        raise
    parts.eval_policy.eval()
    return env, parts, cfg


def load_actor(stored: StoredPolicy):
    """``(actor, obs_dim)``: the SAC actor of ``stored`` (a ``ProbabilisticActor`` with the weights of
    its ``actor_network_params.*`` entries), built from the stored ``algo.model`` without an env, in
    eval mode with ``requires_grad`` off. Raises ``CheckpointError`` for a checkpoint without one."""
    import torch
    from torchrl.data import Bounded

    from wcrl.checkpoint import CheckpointError
    from wcrl.models import sac_actor_critic

    prefix = "actor_network_params."
    sd = {k[len(prefix):]: v for k, v in stored.ckpt["loss"].items() if k.startswith(prefix)}
    if not sd:
        raise CheckpointError(f"{stored.source} has no SAC actor ({prefix}* entries); algo {stored.ckpt.get('algo')!r}")
    first = [v for k, v in sd.items() if k.endswith("weight") and v.dim() == 2]
    obs_dim = int(first[0].shape[1])
    cfg = stored.cfg
    model = OmegaConf.to_container(cfg.algo.model, resolve=True) if "algo" in cfg and "model" in cfg.algo else {}
    actor, _ = sac_actor_critic(obs_dim, Bounded(-1.0, 1.0, shape=(2,), dtype=torch.float32),
                                hidden=tuple(model.get("hidden", (256, 256))), activation=model.get("activation", "relu"))
    try:
        actor.load_state_dict(sd)
    except RuntimeError as exc:
        raise CheckpointError(f"{stored.source}: actor weights do not fit algo.model {model}: {exc}") from exc
    actor.eval()
    actor.requires_grad_(False)
    return actor, obs_dim
