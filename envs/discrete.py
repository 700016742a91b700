"""Discrete (v, w) actions for the DQN ablation (Sec. 3.4.2, docs/thesis_notes.md section 3).

:class:`DiscreteActions` gives the env a one-hot action over a grid of ``n_linear`` linear values
evenly in ``linear_range`` (default [0, 1], i.e. 0, 0.5 and 1 of v_max: the chair never reverses)
times ``n_angular`` angular values evenly in ``angular_range`` (default [-1, 1] of w_max): 3 x 5 =
15 actions. Action ``k`` is the pair ``(linear[k // n_angular], angular[k % n_angular])``.

TorchRL's :class:`~torchrl.envs.transforms.ActionDiscretizer` cannot express this: it bins every
action dimension separately over the spec's full range (MultiOneHot / MultiCategorical, 3 + 5
entries, v over [-1, 1] with interval midpoints/ends), while DQNLoss and QValueActor need one
joint ``OneHot`` over all 15 pairs. The transform is written the same way: ``transform_input_spec``
puts the discrete spec in ``full_action_spec`` in place of the base env's continuous one (the base
env keeps its own ``Bounded`` spec), and the inverse call maps the one-hot (or, with
``categorical=True``, the index) to the continuous ``action`` the base env reads. The rollout keeps
the discrete action (what the replay buffer and the loss see). Batched envs (batch size [N]) get a
spec of shape [N, n]; any leading batch dims of the action are mapped.
"""
from __future__ import annotations

from typing import Sequence

import torch
from torchrl.data import Bounded, Categorical, OneHot
from torchrl.envs.transforms import Transform


class DiscreteActions(Transform):
    """One-hot (or categorical) joint actions over a linear x angular velocity grid.

    Args:
        n_linear: number of linear-velocity values (>= 1), evenly in ``linear_range``.
        n_angular: number of angular-velocity values (>= 1), evenly in ``angular_range``.
        linear_range, angular_range: (low, high) in the base env's normalised action units
            ([-1, 1] is the full velocity range); a single value when the count is 1 is ``low``.
        action_key: the action key of the base env (continuous, 2 values).
        categorical: ``False`` (default): ``OneHot`` spec (DQNLoss / QValueActor ``one_hot``);
            ``True``: ``Categorical`` index spec.
    """

    def __init__(self, n_linear: int = 3, n_angular: int = 5, linear_range: Sequence[float] = (0.0, 1.0),
                 angular_range: Sequence[float] = (-1.0, 1.0), action_key: str = "action", categorical: bool = False):
        n_linear, n_angular = int(n_linear), int(n_angular)
        if n_linear < 1 or n_angular < 1:
            raise ValueError(f"n_linear and n_angular must be >= 1, got {n_linear}, {n_angular}")
        ranges = []
        for name, r in (("linear_range", linear_range), ("angular_range", angular_range)):
            r = [float(x) for x in r]
            if len(r) != 2 or r[1] < r[0] or r[0] < -1.0 or r[1] > 1.0:
                raise ValueError(f"{name} must be (low, high) with -1 <= low <= high <= 1, got {r}")
            ranges.append(r)
        super().__init__(in_keys_inv=[action_key], out_keys_inv=[action_key])
        self.n_linear, self.n_angular = n_linear, n_angular
        self.linear_range, self.angular_range = tuple(ranges[0]), tuple(ranges[1])
        self.action_key = action_key
        self.categorical = bool(categorical)
        lin = torch.linspace(*ranges[0], n_linear) if n_linear > 1 else torch.tensor([ranges[0][0]])
        ang = torch.linspace(*ranges[1], n_angular) if n_angular > 1 else torch.tensor([ranges[1][0]])
        table = torch.stack(torch.meshgrid(lin, ang, indexing="ij"), -1).reshape(-1, 2)
        self.register_buffer("table", table.to(torch.float32))  # [n, 2]: row k = (v, w) of action k

    @property
    def n(self) -> int:
        return self.n_linear * self.n_angular

    def __repr__(self) -> str:
        return (f"{type(self).__name__}(n_linear={self.n_linear}, n_angular={self.n_angular}, "
                f"linear_range={self.linear_range}, angular_range={self.angular_range}, categorical={self.categorical})")

    # ------------------------------------------------------------------ specs
    def transform_input_spec(self, input_spec):
        parent = self.parent
        if parent is None:
            raise RuntimeError(f"{type(self).__name__} must be attached to an env (TransformedEnv)")
        cont = parent.full_action_spec_unbatched[self.action_key]
        if not isinstance(cont, Bounded) or tuple(cont.shape) != (2,):
            raise TypeError(f"{type(self).__name__} needs a Bounded (v, w) action spec of shape [2], got {cont}")
        dev = cont.device
        self.table = self.table.to(device=dev, dtype=cont.dtype)
        batch = tuple(parent.batch_size)
        if self.categorical:
            spec = Categorical(self.n, shape=(*batch,), dtype=torch.int64, device=dev)
        else:
            # int64 like QValueActor's one-hot output, so random and greedy actions share a dtype
            spec = OneHot(self.n, shape=(*batch, self.n), dtype=torch.int64, device=dev)
        input_spec["full_action_spec", self.action_key] = spec
        return input_spec

    # ------------------------------------------------------------------ action mapping
    def index(self, action: torch.Tensor) -> torch.Tensor:
        """Action indices (shape ``action.shape[:-1]`` for one-hot, ``action.shape`` for categorical)."""
        if self.categorical:
            idx = action.long()
        else:
            if action.shape[-1] != self.n:
                raise ValueError(f"one-hot action must have {self.n} entries, got shape {tuple(action.shape)}")
            a = action.long()
            if (a.sum(-1) < 1).any():  # e.g. QValueActor's one-hot of NaN action values
                raise ValueError("one-hot action with no entry set (NaN action values?)")
            idx = a.argmax(-1)  # the first of tied entries (QValueActor marks every maximum)
        if ((idx < 0) | (idx >= self.n)).any():
            raise ValueError(f"action index out of range [0, {self.n}): {idx.tolist()}")
        return idx

    def to_continuous(self, action: torch.Tensor) -> torch.Tensor:
        """The continuous (v, w) in [-1, 1] of a discrete action (any leading batch dims)."""
        return self.table.to(action.device)[self.index(action)]

    def _inv_apply_transform(self, action: torch.Tensor) -> torch.Tensor:
        # called by Transform._inv_call on a shallow copy of the step input: the base env reads
        # the continuous action, the rollout keeps the discrete one
        return self.to_continuous(action)
