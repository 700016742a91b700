"""Actor-critic networks built from TorchRL modules (Table 3.3: 2 x 256 ReLU MLPs).

``sac_actor_critic`` returns the tanh-squashed Gaussian actor (Sec. 3.4.2, Eq. 3.25) as a
``ProbabilisticActor`` and the Q-network as a ``ValueOperator`` over (observation, action);
SACLoss makes the twin critics from it.
"""
from __future__ import annotations

from typing import Sequence

from tensordict.nn import NormalParamExtractor, TensorDictModule
from torch import nn
from torchrl.data import TensorSpec
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal, ValueOperator

_ACTIVATIONS = {"relu": nn.ReLU, "tanh": nn.Tanh, "elu": nn.ELU, "silu": nn.SiLU}


def _activation(name: str):
    if name not in _ACTIVATIONS:
        raise ValueError(f"unknown activation {name!r}; expected one of {sorted(_ACTIVATIONS)}")
    return _ACTIVATIONS[name]


def sac_actor_critic(obs_dim: int, action_spec: TensorSpec, hidden: Sequence[int] = (256, 256), activation: str = "relu",
                     min_scale: float = 1e-4, obs_key: str = "observation") -> tuple[ProbabilisticActor, ValueOperator]:
    act = _activation(activation)
    n_act = action_spec.shape[-1]
    actor_net = nn.Sequential(
        MLP(in_features=obs_dim, out_features=2 * n_act, num_cells=list(hidden), activation_class=act),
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
    qnet = MLP(in_features=obs_dim + n_act, out_features=1, num_cells=list(hidden), activation_class=act)
    qvalue = ValueOperator(qnet, in_keys=[obs_key, "action"])
    return actor, qvalue
