"""Agreeability reward of the "original SAC" baseline (Table 4.2, Eq. 4.15, docs/thesis_notes.md §5).

:class:`AgreeabilityReward` adds ``weight * psi`` to the env reward, with

    psi = exp(-k ||a_h - a||)                                         (4.15)

``a_h`` = ``user_action``, the (noisy) user command of the current step, i.e. the one in the
observation the agent acted on (the root tensordict of the step), and ``a`` = the executed
``action`` clipped to [-1, 1] as the env clips it; ``||.||`` is the Euclidean norm over (v, w) in
normalised units, so psi is in [exp(-2 sqrt(2) k), 1]. psi is also written under ``agreeability``
[..., 1] in the next tensordict (evaluation reads the action similarity from it); at a reset, when
no action has been executed yet, it is 0.

Defaults ``k = 1.0``, ``weight = 1.0`` (the thesis gives no constants): with the shared-control
reward of Eq. 4.13 (a survival bonus of 0.1 and proximity / speed terms of the same order) a weight of
1 makes agreeing with the user the dominant per-step term, the point of the baseline. Used through
``conf/algo/sac_agreeability.yaml`` (``algo.env_transforms``, appended by
:func:`wcrl.envs.factory.make_train_env` after the episode statistics: ``episode_reward`` is then the
env's own return, without the bonus; the ``reward`` the loss learns from includes it).
"""
from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data import Bounded, Composite
from torchrl.envs.transforms import Transform

__all__ = ["AgreeabilityReward", "agreeability"]


def agreeability(user_action: torch.Tensor, action: torch.Tensor, k: float = 1.0) -> torch.Tensor:
    """psi = exp(-k ||a_h - a||) over the last dim, keepdim (Eq. 4.15); ``action`` is clipped to [-1, 1]."""
    d = (user_action - action.clamp(-1.0, 1.0)).norm(dim=-1, keepdim=True)
    return torch.exp(-float(k) * d)


class AgreeabilityReward(Transform):
    """``reward += weight * exp(-k ||user_action - action||)``; writes ``agreeability`` (psi).

    Args:
        k: sharpness (> 0), per normalised action unit (default 1.0).
        weight: scale of the bonus (default 1.0).
        user_key, action_key, out_key: the keys read and written.
    """

    def __init__(self, k: float = 1.0, weight: float = 1.0, user_key: str = "user_action", action_key: str = "action",
                 out_key: str = "agreeability"):
        super().__init__(in_keys=["reward"], out_keys=["reward"])
        if not float(k) > 0:
            raise ValueError(f"AgreeabilityReward k must be > 0, got {k}")
        self.k, self.weight = float(k), float(weight)
        self.user_key, self.action_key, self.out_key = user_key, action_key, out_key

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        for key in (self.user_key, self.action_key):
            if key not in tensordict.keys():
                raise KeyError(f"AgreeabilityReward needs {key!r} in the step's tensordict (is the env a shared-control env?)")
        a_h, a = tensordict.get(self.user_key), tensordict.get(self.action_key)
        if a.shape[-1] != a_h.shape[-1]:
            raise ValueError(f"AgreeabilityReward: {self.action_key!r} {tuple(a.shape)} and {self.user_key!r} "
                             f"{tuple(a_h.shape)} differ (a continuous 2-value action is needed)")
        psi = agreeability(a_h, a.to(a_h.dtype), self.k)
        reward = next_tensordict.get("reward")
        next_tensordict.set("reward", reward + self.weight * psi.to(reward.dtype).reshape(reward.shape))
        next_tensordict.set(self.out_key, psi.to(torch.float32))
        return next_tensordict

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        tensordict_reset.set(self.out_key, torch.zeros((*tensordict_reset.batch_size, 1), dtype=torch.float32,
                                                       device=tensordict_reset.device))
        return tensordict_reset

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        observation_spec[self.out_key] = Bounded(0.0, 1.0, shape=(*observation_spec.shape, 1), dtype=torch.float32,
                                                 device=observation_spec.device)
        return observation_spec

    def transform_reward_spec(self, reward_spec):
        return reward_spec
