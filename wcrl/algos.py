"""Algorithm builders: the ``algo`` config group names one with ``builder:`` (Sec. 3.4.2).

A builder takes the algo config and the training env and returns :class:`AlgoParts`: the
exploration policy the collector runs, the deterministic policy for evaluation, the TorchRL loss
(instantiated from ``algo.loss`` with Hydra, so swapping the loss is one config choice), the
target-network updater and optionally a per-batch hook (``on_collect``: DQN's epsilon schedule).
Env transforms an algorithm needs (DQN: :class:`wcrl.envs.DiscreteActions`) are listed in
``algo.env_transforms`` and applied by :func:`wcrl.envs.factory.make_train_env` to the training and the
evaluation env. The training loop (:mod:`wcrl.train`) is generic over these parts and builds one
optimizer per parameter group of the loss (:func:`param_groups`).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Optional

import torch
from omegaconf import DictConfig
from torch import nn
from tensordict.nn import TensorDictSequential
from torchrl.data import OneHot
from torchrl.modules import EGreedyModule, QValueActor
from torchrl.modules.models import DuelingMlpDQNet
from torchrl.objectives import LossModule

from wcrl.losses import FusedSoftUpdate

from .models import _activation, sac_actor_critic
from .safe_config import instantiate  # allowlisted _target_ only (a loaded config is data, never code)


@dataclass
class AlgoParts:
    policy: nn.Module  # what the collector runs (stochastic for SAC)
    eval_policy: nn.Module  # run under ExplorationType.DETERMINISTIC
    loss: LossModule
    target_updater: Any
    actor: nn.Module  # the part that is exported / shipped
    # called by the training loop after each collected batch (and once before the first one) with
    # the total number of env steps collected so far, resumed runs included: exploration schedules
    # that are a function of the step count are then resumed exactly without checkpointing them
    on_collect: Optional[Callable[[int], None]] = None


def param_groups(loss: LossModule) -> dict[str, list[nn.Parameter]]:
    """Trainable parameters of a TorchRL loss grouped by their top-level name
    (``actor_network_params``, ``qvalue_network_params``, ``log_alpha`` for SAC;
    ``value_network_params`` for DQN). Target parameters are buffers, not listed."""
    groups: dict[str, list[nn.Parameter]] = {}
    for name, p in loss.named_parameters():
        if p.requires_grad:
            groups.setdefault(name.split(".")[0], []).append(p)
    return groups


def is_loss_key(key: str) -> bool:
    """Loss entries to add up: TorchRL names them ``loss_*`` (SAC) or ``loss`` (DQN)."""
    return key == "loss" or key.startswith("loss_")


def gradient_step(loss: LossModule, optimizers: dict, target_updater, batch, grad_clip: float | None = None) -> dict:
    """One update of ``wcrl.train``: the summed losses of ``batch`` backpropagated, each parameter group's
    gradient norm clipped to ``grad_clip`` (when set), every optimizer stepped, then the target networks
    (``target_updater.step()``). Returns the loss entries (and alpha, entropy, kl) as detached tensors, read
    only when logged: on a GPU a float per update would wait for each one. ``scripts/bench/bench_sac.py``
    times this same function, without the simulator."""
    losses = loss(batch)
    total = sum(v for k, v in losses.items() if is_loss_key(k))
    for o in optimizers.values():
        o.zero_grad(set_to_none=True)
    total.backward()
    if grad_clip:
        for group in param_groups(loss).values():
            torch.nn.utils.clip_grad_norm_(group, float(grad_clip))
    for o in optimizers.values():
        o.step()
    target_updater.step()
    return {k: v.detach() for k, v in losses.items() if is_loss_key(k) or k in ("alpha", "entropy", "kl")}


def build_sac(algo: DictConfig, env) -> AlgoParts:
    """SAC with automatic temperature (Table 3.3 defaults in conf/algo/sac.yaml), or user-compliant SAC
    (conf/algo/uc_sac.yaml: the same networks, ``wcrl.losses.UserCompliantSACLoss``).
    ``algo.model.shared_features`` (optional, default null): actor and critic share a feature MLP (Fig. 4.4)."""
    obs_dim = env.observation_spec["observation"].shape[-1]
    action_spec = env.full_action_spec_unbatched["action"] if hasattr(env, "full_action_spec_unbatched") else env.action_spec
    actor, qvalue = sac_actor_critic(obs_dim, action_spec, hidden=tuple(algo.model.hidden), activation=algo.model.activation,
                                     shared_features=algo.model.get("shared_features"))
    loss_factory: Callable = instantiate(algo.loss, where="algo.loss")
    loss = loss_factory(actor_network=actor, qvalue_network=qvalue, action_spec=action_spec)
    loss.make_value_estimator(gamma=algo.gamma)
    updater = FusedSoftUpdate(loss, tau=algo.tau)  # TorchRL's SoftUpdate, one fused lerp per step
    with torch.no_grad():  # materialise any lazy layer
        actor(env.fake_tensordict().reshape(-1)[:1])
    return AlgoParts(policy=actor, eval_policy=actor, loss=loss, target_updater=updater, actor=actor)


def linear_epsilon(eps_init: float, eps_end: float, annealing_steps: int, steps: int) -> float:
    """Epsilon after ``steps`` env steps: linear from ``eps_init`` to ``eps_end`` over ``annealing_steps``."""
    if annealing_steps <= 0:
        return float(eps_end)
    frac = min(1.0, max(0, steps) / float(annealing_steps))
    return float(eps_init + frac * (eps_end - eps_init))


def build_dqn(algo: DictConfig, env) -> AlgoParts:
    """Dueling double DQN (the discrete ablation of Sec. 3.4.2; conf/algo/dqn.yaml).

    The env must have a one-hot action spec: ``algo.env_transforms`` adds
    :class:`wcrl.envs.DiscreteActions` (3 linear x 5 angular values). The Q-network is TorchRL's
    ``DuelingMlpDQNet`` (a shared trunk of ``algo.model.hidden`` layers, then value and advantage
    streams with ``algo.model.head_hidden`` hidden layers each) in a ``QValueActor``; the collector
    runs it followed by an ``EGreedyModule`` whose epsilon is annealed linearly from
    ``exploration.eps_init`` to ``eps_end`` over ``annealing_steps`` env steps (``on_collect``);
    the loss is ``algo.loss`` (double DQN, delayed target); the target updater ``algo.target_update``
    (SoftUpdate or HardUpdate, instantiated with the loss)."""
    obs_dim = env.observation_spec["observation"].shape[-1]
    action_spec = env.full_action_spec_unbatched["action"]
    if not isinstance(action_spec, OneHot):
        raise TypeError(f"DQN needs a one-hot action spec, the env has {type(action_spec).__name__}: add "
                        "wcrl.envs.DiscreteActions to algo.env_transforms")
    n_actions = int(action_spec.space.n)
    act = _activation(algo.model.activation)
    hidden = [int(h) for h in algo.model.hidden]
    head = [int(h) for h in algo.model.get("head_hidden", [])]
    if not hidden:
        raise ValueError("algo.model.hidden must list at least one layer size")
    net = DuelingMlpDQNet(
        n_actions,
        mlp_kwargs_feature={"in_features": obs_dim, "num_cells": hidden[:-1], "out_features": hidden[-1],
                            "activation_class": act, "activate_last_layer": True},
        mlp_kwargs_output={"in_features": hidden[-1], "num_cells": head, "depth": len(head), "activation_class": act},
    )
    actor = QValueActor(net, in_keys=["observation"], spec=action_spec)
    ex = algo.exploration
    eps_init, eps_end, annealing = float(ex.eps_init), float(ex.eps_end), int(ex.annealing_steps)
    egreedy = EGreedyModule(action_spec, eps_init=eps_init, eps_end=eps_end, annealing_num_steps=max(1, annealing))
    policy = TensorDictSequential(actor, egreedy)
    loss_factory: Callable = instantiate(algo.loss, where="algo.loss")
    loss = loss_factory(value_network=actor, action_space=action_spec)
    loss.make_value_estimator(gamma=algo.gamma)
    updater = instantiate(algo.target_update, where="algo.target_update")(loss)

    def on_collect(steps: int) -> None:
        # set from the absolute step count (EGreedyModule.step(n) loops n times and would restart
        # from eps_init after a resume)
        egreedy.eps.fill_(linear_epsilon(eps_init, eps_end, annealing, steps))

    return AlgoParts(policy=policy, eval_policy=actor, loss=loss, target_updater=updater, actor=actor,
                     on_collect=on_collect)
