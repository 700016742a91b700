"""A person in the simulated user's place (issue 21): the person's command as ``user_action``.

In the shared-control env (:mod:`wcrl.envs.shared_control`) the user's command comes from the
autonomous user and its noise model (``user_action_clean`` -> ``user_action``). With a person at
the keyboard, joystick or head camera, :class:`PersonCommand` writes ``user_action`` instead: at
every reset and every step it asks ``source(tensordict)`` for the person's current command (the
new state's raw keys are in the tensordict, so a source may look at them), so the command enters
the observation at the same point of the step as the simulated user's does, and the risk, the
user prior and the observation are built from it by the very transforms of training
(:func:`wcrl.envs.shared_control.make_person_shared_control_env`).

Unbatched envs only (one person drives one chair).
"""
from __future__ import annotations

import math
from typing import Callable, Sequence

import torch
from tensordict import TensorDictBase
from torchrl.data import Bounded, Composite
from torchrl.envs.transforms import Transform

__all__ = ["PersonCommand"]


class PersonCommand(Transform):
    """``user_action`` [2] in [-1, 1] = ``source(tensordict)`` at every reset and step.

    ``source``: a callable returning the person's normalised ``(v, w)``; a value outside [-1, 1]
    is clipped, a non-finite one raises ``ValueError``. ``last`` holds the latest command.
    """

    def __init__(self, source: Callable[[TensorDictBase], Sequence[float]], out_key: str = "user_action"):
        super().__init__(in_keys=[], out_keys=[out_key])
        if not callable(source):
            raise TypeError(f"PersonCommand source must be callable (tensordict -> (v, w)), got {type(source).__name__}")
        self.source = source
        self.last = torch.zeros(2)

    def _command(self, td: TensorDictBase) -> torch.Tensor:
        if td.batch_size != torch.Size([]):
            raise ValueError(f"PersonCommand drives one chair: the env must be unbatched, got batch {tuple(td.batch_size)}")
        raw = self.source(td)
        vals = [float(x) for x in (raw.tolist() if hasattr(raw, "tolist") else raw)]
        if len(vals) != 2:
            raise ValueError(f"the person's command must be (v, w), got {raw!r}")
        if not all(math.isfinite(x) for x in vals):
            raise ValueError(f"the person's command is not finite: {vals}")
        self.last = torch.tensor(vals, dtype=torch.float32).clamp(-1.0, 1.0)
        return self.last.clone()

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        next_tensordict.set(self.out_keys[0], self._command(next_tensordict))
        return next_tensordict

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        return self._call(tensordict_reset)

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        observation_spec[self.out_keys[0]] = Bounded(-1.0, 1.0, shape=(*observation_spec.shape, 2), dtype=torch.float32,
                                                     device=observation_spec.device)
        return observation_spec
