"""Polyak target update in one fused op: TorchRL's ``SoftUpdate`` with a faster ``step``.

theta_bar <- (1 - tau) theta_bar + tau theta for every target parameter (SAC v2's target critics,
Haarnoja et al. 2018, Algorithm 1; the thesis's Table 3.3 uses tau = 0.005). ``SoftUpdate.step``
walks its source and target TensorDicts key by key and calls ``lerp_`` once per tensor (about
0.3-0.4 ms per update for SAC's six critic tensors on one CPU thread, ~5 % of a wcrl training
step). :class:`FusedSoftUpdate` is a ``SoftUpdate`` (same constructor, same ``init_``, same
``state_dict``; ``isinstance(u, SoftUpdate)`` holds) whose ``step`` makes one
``torch._foreach_lerp_`` call over the same tensors, collected once. ``SoftUpdate`` itself
holds the tensors it found at ``init_`` (a shallow copy of the loss's parameter TensorDicts),
so collecting them once changes nothing; the results are bitwise those of ``SoftUpdate``
(tests/test_fast_sac.py).
"""
from __future__ import annotations

import torch
from torchrl.objectives import SoftUpdate

__all__ = ["FusedSoftUpdate"]


class FusedSoftUpdate(SoftUpdate):
    """:class:`torchrl.objectives.SoftUpdate` with ``step`` as one ``torch._foreach_lerp_``."""

    def _pairs(self) -> tuple[list[torch.Tensor], list[torch.Tensor]]:
        pairs = self.__dict__.get("_fused_pairs")
        if pairs is None:
            sources, targets = [], []
            for key, source in self._sources.items(True, True):
                key = key if isinstance(key, tuple) else (key,)
                target = self._targets.get(("target_" + key[0], *key[1:]))
                if target.requires_grad:
                    raise RuntimeError(f"the target parameter {key} is part of a graph.")
                sources.append(source.data)
                targets.append(target.data)
            pairs = self.__dict__["_fused_pairs"] = (sources, targets)
        return pairs

    def init_(self) -> None:
        self.__dict__.pop("_fused_pairs", None)
        super().init_()

    def step(self) -> None:
        if not self.initialized:
            raise RuntimeError(f"{type(self).__name__} must be initialized (`init_()`) before calling step()")
        sources, targets = self._pairs()
        torch._foreach_lerp_(targets, sources, 1 - self.eps)
