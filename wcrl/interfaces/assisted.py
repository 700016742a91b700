"""A learned assistive model between a person and the simulated chair (issue 21).

* :func:`resolve_assist`: ``--assist`` / ``assist=``: ``none``, ``dlaff_sonar`` / ``dlaff_lidar``, a
  ``policies/manifest.yaml`` name (``uc_sac_laggy_footprint``, ``uc_sac_laggy_dr``, ...) or a checkpoint path.
* :func:`load_assistive_model`: the checkpoint through :func:`wcrl.evaluate.load_policy` (sealed,
  allowlisted config, weights into the algo's loss), refused unless it is a shared-control model;
  returns its config with the world, the evaluation start and the randomization of the drive.
* :func:`person_env`: that config's chair with :class:`wcrl.envs.person.PersonCommand` in the
  simulated user's place (:func:`wcrl.envs.shared_control.make_person_shared_control_env`): the
  model's observation is its training observation (sonars, odometry v and w, the person's command
  as ``user_action``, its risk; the prior is computed as in training).
* :func:`policy_assist`: the model's deterministic action as a teleop ``assist(user, td)`` hook.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

__all__ = ["AssistiveModel", "resolve_assist", "load_assistive_model", "person_env", "policy_assist", "BUILTIN_ASSISTS"]

BUILTIN_ASSISTS = ("none", "dlaff_sonar", "dlaff_lidar")


def resolve_assist(name: str | None) -> str:
    """``none`` / a DLAFF name as given; a manifest name -> its checkpoint path; else the path as given."""
    s = "none" if name is None else str(name).strip()
    if s.lower() in ("", "none", "null", "off"):
        return "none"
    if s in BUILTIN_ASSISTS:
        return s
    if "/" not in s and not s.endswith((".pt", ".pth")):
        import yaml

        from wcrl.envs.autonomous_user import project_root

        manifest = project_root() / "policies" / "manifest.yaml"
        entries = yaml.safe_load(manifest.read_text()) if manifest.is_file() else {}
        if s in (entries or {}):
            return str(project_root() / entries[s])
        raise ValueError(f"--assist {s!r}: not none, {BUILTIN_ASSISTS[1]}, {BUILTIN_ASSISTS[2]}, a checkpoint path or a "
                         f"policies/manifest.yaml entry ({sorted(entries or {})})")
    return s


@dataclass
class AssistiveModel:
    """A loaded shared-control model: ``policy`` (TorchRL, reads ``observation``, writes ``action``),
    ``cfg`` (its training config, plain, with the drive's world / task / randomization), ``name``
    (the algo), ``path`` (the checkpoint)."""

    policy: Any
    cfg: dict
    name: str
    path: Path


def load_assistive_model(checkpoint: str | Path, world: Mapping | None = None, scenario: str | None = None,
                         randomization: Mapping | None = None) -> AssistiveModel:
    """The shared-control model of ``checkpoint`` for driving ``world`` (a world config; None: the
    checkpoint's own), ``scenario`` (evaluation resets from its start, no jitter) and
    ``randomization`` (None: none, as a person's drive in :mod:`wcrl.evaluate_shared`)."""
    from omegaconf import DictConfig, OmegaConf

    from wcrl.envs.autonomous_user import resolve_checkpoint_path
    from wcrl.evaluate import load_policy, stored_config

    path = resolve_checkpoint_path(str(checkpoint), "assistive-model checkpoint")
    if world is not None and not isinstance(world, DictConfig):
        world = OmegaConf.create(dict(world))
    task = {"reset_mode": "eval", "eval_start_jitter": 0.0, "eval_yaw_jitter_deg": 0.0,
            "scenario": str(scenario) if scenario else None}
    mode = OmegaConf.select(stored_config(path), "task.reward.mode")  # refuse before anything is built
    if mode != "shared_control":
        raise ValueError(f"{checkpoint}: not a shared-control (assistive) model: its task is {mode!r}; "
                         "use a UC-SAC or agreeability-SAC checkpoint (policies/manifest.yaml: uc_sac_*, sac_agreeability_*)")
    env, policy, cfg = load_policy(path, world, task)
    env.close()
    OmegaConf.set_struct(cfg, False)
    if randomization is None:
        from wcrl.evaluate_shared import conf_option

        randomization = conf_option("randomization", "none")
    cfg.randomization = randomization if isinstance(randomization, DictConfig) else OmegaConf.create(dict(randomization))
    policy.eval()
    return AssistiveModel(policy, OmegaConf.to_container(cfg, resolve=True), str(cfg.algo.name), path)


def person_env(model_cfg: Mapping, source: Callable, seed: int = 0):
    """The shared-control env of ``model_cfg`` (an :attr:`AssistiveModel.cfg`) with the person's
    command from ``source(td) -> (v, w)`` as ``user_action``."""
    from wcrl.envs.factory import make_base_env
    from wcrl.envs.person import PersonCommand
    from wcrl.envs.shared_control import make_person_shared_control_env

    base = make_base_env(model_cfg, seed)
    try:
        return make_person_shared_control_env(model_cfg, base, PersonCommand(source))
    except BaseException:
        base.close()
        raise


def policy_assist(policy) -> Callable:
    """``assist(user, td) -> action``: the model's deterministic action on ``td["observation"]``
    (what :mod:`wcrl.evaluate_shared` executes with ``eval.deterministic``)."""
    import torch
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    def assist(user, td):
        with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
            out = policy(td.select("observation").clone())
        return out["action"].detach().cpu().numpy().reshape(2).astype(np.float64)

    return assist
