"""Actor-critic networks built from TorchRL modules (Table 3.3: 2 x 256 ReLU MLPs).

``sac_actor_critic`` returns the tanh-squashed Gaussian actor (Sec. 3.4.2, Eq. 3.25) as a
``ProbabilisticActor`` and the Q-network as a ``ValueOperator`` over (observation, action);
SACLoss makes the twin critics from it.

``shared_features`` (``algo.model.shared_features``, Fig. 4.4): actor and critic share a feature
MLP over the observation (those layer sizes, activated); the actor is then trunk -> ``hidden`` ->
(loc, scale) (still one plain ``nn.Sequential`` of Linear/activation layers, so the policy exports as
before) and the critic Q(s, a) = head([trunk(s), a]) with a ``hidden`` head. The losses keep the
trunk shared (``separate_losses``) and train it with the actor loss (see ``wcrl.losses.FastSACLoss``);
they take the plain-autograd path, not FastSACLoss's kernel.
"""
from __future__ import annotations

from typing import Sequence

import torch
from tensordict.nn import NormalParamExtractor, TensorDictModule
from torch import nn
from torchrl.data import TensorSpec
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal, ValueOperator

_ACTIVATIONS = {"relu": nn.ReLU, "tanh": nn.Tanh, "elu": nn.ELU, "silu": nn.SiLU}


def _activation(name: str):
    if name not in _ACTIVATIONS:
        raise ValueError(f"unknown activation {name!r}; expected one of {sorted(_ACTIVATIONS)}")
    return _ACTIVATIONS[name]


class SharedTrunkQ(nn.Module):
    """Q(s, a) = head([trunk(s), a]) with a trunk shared with the actor (Fig. 4.4)."""

    def __init__(self, trunk: nn.Module, head: nn.Module):
        super().__init__()
        self.trunk, self.head = trunk, head

    def forward(self, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return self.head(torch.cat([self.trunk(observation), action], -1))


def sac_actor_critic(obs_dim: int, action_spec: TensorSpec, hidden: Sequence[int] = (256, 256), activation: str = "relu",
                     min_scale: float = 1e-4, obs_key: str = "observation",
                     shared_features: Sequence[int] | None = None) -> tuple[ProbabilisticActor, ValueOperator]:
    act = _activation(activation)
    n_act = action_spec.shape[-1]
    shared = [int(h) for h in shared_features or []]
    trunk = []  # the shared feature layers (module objects used by both networks)
    for i, h in enumerate(shared):
        trunk += [nn.Linear(shared[i - 1] if i else obs_dim, h), act()]
    feat = shared[-1] if shared else obs_dim
    head = MLP(in_features=feat, out_features=2 * n_act, num_cells=list(hidden), activation_class=act)
    actor_net = nn.Sequential(
        nn.Sequential(*trunk, *head) if trunk else head,
        NormalParamExtractor(scale_mapping="biased_softplus_1.0", scale_lb=min_scale),
    )
    actor = ProbabilisticActor(
        TensorDictModule(actor_net, in_keys=[obs_key], out_keys=["loc", "scale"]),
        in_keys=["loc", "scale"],
        spec=action_spec,
        distribution_class=TanhNormal,
        distribution_kwargs={"low": action_spec.space.low, "high": action_spec.space.high},
        return_log_prob=False,
        default_interaction_type="random",
    )
    qnet = MLP(in_features=feat + n_act, out_features=1, num_cells=list(hidden), activation_class=act)
    if trunk:
        qnet = SharedTrunkQ(nn.Sequential(*trunk), qnet)
    qvalue = ValueOperator(qnet, in_keys=[obs_key, "action"])
    return actor, qvalue
