"""Algorithm builders: the ``algo`` config group names one with ``builder:`` (Sec. 3.4.2).

A builder takes the algo config and the training env and returns :class:`AlgoParts`: the
exploration policy the collector runs, the deterministic policy for evaluation, the TorchRL loss
(instantiated from ``algo.loss`` with Hydra, so swapping the loss is one config choice), and the
target-network updater. The training loop (:mod:`wcrl.train`) is generic over these parts and
builds one optimizer per parameter group of the loss (:func:`param_groups`).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import hydra
import torch
from omegaconf import DictConfig
from torch import nn
from torchrl.objectives import LossModule, SoftUpdate

from .models import sac_actor_critic


@dataclass
class AlgoParts:
    policy: nn.Module  # what the collector runs (stochastic for SAC)
    eval_policy: nn.Module  # run under ExplorationType.DETERMINISTIC
    loss: LossModule
    target_updater: Any
    actor: nn.Module  # the part that is exported / shipped


def param_groups(loss: LossModule) -> dict[str, list[nn.Parameter]]:
    """Trainable parameters of a TorchRL loss grouped by their top-level name
    (``actor_network_params``, ``qvalue_network_params``, ``log_alpha`` for SAC;
    ``value_network_params`` for DQN). Target parameters are buffers, not listed."""
    groups: dict[str, list[nn.Parameter]] = {}
    for name, p in loss.named_parameters():
        if p.requires_grad:
            groups.setdefault(name.split(".")[0], []).append(p)
    return groups


def build_sac(algo: DictConfig, env) -> AlgoParts:
    """SAC with automatic temperature (Table 3.3 defaults in conf/algo/sac.yaml)."""
    obs_dim = env.observation_spec["observation"].shape[-1]
    action_spec = env.full_action_spec_unbatched["action"] if hasattr(env, "full_action_spec_unbatched") else env.action_spec
    actor, qvalue = sac_actor_critic(obs_dim, action_spec, hidden=tuple(algo.model.hidden), activation=algo.model.activation)
    loss_factory: Callable = hydra.utils.instantiate(algo.loss)
    loss = loss_factory(actor_network=actor, qvalue_network=qvalue, action_spec=action_spec)
    loss.make_value_estimator(gamma=algo.gamma)
    updater = SoftUpdate(loss, tau=algo.tau)
    with torch.no_grad():  # materialise any lazy layer
        actor(env.fake_tensordict().reshape(-1)[:1])
    return AlgoParts(policy=actor, eval_policy=actor, loss=loss, target_updater=updater, actor=actor)
