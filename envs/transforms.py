"""Observation assembly: raw env keys -> the policy's normalised observation vector.

The autonomous agent's 16-value observation (Sec. 3.4.1) is 11 sonar ranges, v and w from
odometry, the goal distance and heading difference (Algorithm 3) and the pitch, each normalised
to [0, 1]. :class:`ObservationAssembler` builds any such vector from a list of
:class:`ObsEntry` (key, optional indices, physical low/high), so ablations (no IMU, LiDAR) and the
17-value shared-control observation (Sec. 4.4) are config, not code: ``conf/sensors/*.yaml``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import torch
from tensordict import TensorDictBase
from torchrl.data import Bounded, Composite
from torchrl.envs.transforms import Transform


@dataclass(frozen=True)
class ObsEntry:
    """``key[index]`` mapped linearly from [low, high] to [0, 1] (then clipped)."""

    key: str
    low: float | Sequence[float]
    high: float | Sequence[float]
    index: Sequence[int] | None = None

    @classmethod
    def from_mapping(cls, m: Mapping[str, Any]) -> "ObsEntry":
        m = dict(m)
        unknown = sorted(set(m) - {"key", "low", "high", "index"})
        if unknown or "key" not in m or "low" not in m or "high" not in m:
            raise ValueError(f"observation entry {m} needs key, low, high (and optional index); unknown: {unknown}")
        idx = m.get("index")
        return cls(str(m["key"]), _tuple(m["low"]), _tuple(m["high"]), None if idx is None else tuple(int(i) for i in idx))


def _tuple(v):
    return tuple(float(x) for x in v) if isinstance(v, (list, tuple)) or hasattr(v, "__iter__") and not isinstance(v, str) else float(v)


class ObservationAssembler(Transform):
    """Concatenate and normalise raw keys into ``out_key`` (default ``"observation"``) in [0, 1].

    Args:
        entries: the pieces, in order (see :class:`ObsEntry`).
        out_key: the key written.

    A NaN in any input raises ``ValueError`` naming the key (a broken sensor must not become a
    plausible observation); +-inf saturates to 1 / 0 like any out-of-range reading.
    """

    def __init__(self, entries: Sequence[ObsEntry | Mapping], out_key: str = "observation"):
        entries = [e if isinstance(e, ObsEntry) else ObsEntry.from_mapping(e) for e in entries]
        if not entries:
            raise ValueError("ObservationAssembler needs at least one entry")
        in_keys = list(dict.fromkeys(e.key for e in entries))
        super().__init__(in_keys=in_keys, out_keys=[out_key])
        self.entries = entries
        self._sizes: list[int] | None = None

    def _build(self, spec: Composite) -> None:
        lows, highs, sizes = [], [], []
        self._index = []
        for e in self.entries:
            if e.key not in spec.keys():
                raise KeyError(f"observation entry {e.key!r} is not an env key; env keys: {sorted(spec.keys())}")
            n_key = spec[e.key].shape[-1]
            idx = list(range(n_key)) if e.index is None else list(e.index)
            if any(not 0 <= i < n_key for i in idx):
                raise IndexError(f"observation entry {e.key!r} index {list(idx)} out of range for size {n_key}")
            n = len(idx)
            lo = list(e.low) if isinstance(e.low, tuple) else [e.low] * n
            hi = list(e.high) if isinstance(e.high, tuple) else [e.high] * n
            if len(lo) != n or len(hi) != n:
                raise ValueError(f"observation entry {e.key!r}: low/high must be scalars or have {n} values")
            if any(h <= l for l, h in zip(lo, hi)):
                raise ValueError(f"observation entry {e.key!r}: every high must exceed its low")
            lows += lo
            highs += hi
            sizes.append(n)
            self._index.append(None if e.index is None else torch.tensor(idx))
        self.register_buffer("_low", torch.tensor(lows, dtype=torch.float32))
        self.register_buffer("_scale", 1.0 / (torch.tensor(highs, dtype=torch.float32) - self._low))
        self._sizes = sizes

    @property
    def size(self) -> int:
        if self._sizes is None:
            raise RuntimeError("the assembler is not attached to an env yet")
        return sum(self._sizes)

    def _assemble(self, td: TensorDictBase) -> torch.Tensor:
        if self._sizes is None:  # used before the env's specs were read
            parent = self.parent
            if parent is None:
                raise RuntimeError("ObservationAssembler must be attached to an env (TransformedEnv)")
            self._build(parent.observation_spec)
        parts = []
        for e, idx in zip(self.entries, self._index):
            x = td.get(e.key)
            parts.append(x if idx is None else x.index_select(-1, idx))
        x = torch.cat(parts, -1)
        obs = ((x - self._low) * self._scale).clamp_(0.0, 1.0)
        if torch.isnan(obs).any():
            bad = [e.key for e in self.entries if torch.isnan(td.get(e.key)).any()]
            raise ValueError(f"NaN in sensor data for observation key(s) {bad}")
        return obs

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        next_tensordict.set(self.out_keys[0], self._assemble(next_tensordict))
        return next_tensordict

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        return self._call(tensordict_reset)

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        if self._sizes is None:
            self._build(observation_spec)
        ref = observation_spec[self.entries[0].key]
        observation_spec[self.out_keys[0]] = Bounded(0.0, 1.0, shape=(*ref.shape[:-1], self.size), dtype=torch.float32, device=ref.device)
        return observation_spec


def autonomous_observation(max_range: float = 3.0, v_max: float = 0.67, w_max: float = 1.3, max_goal_distance: float = 10.0, pitch_range: float = math.radians(30), use_pitch: bool = True, range_key: str = "sonar") -> list[ObsEntry]:
    """The 16 observation entries of Sec. 3.4.1 (15 without the IMU pitch).

    Normalisation: ranges over [0, max_range]; v, w over [-max, max]; goal distance over
    [0, max_goal_distance] (clipped beyond); heading difference over [-pi, pi]; pitch over
    [-pitch_range, pitch_range] (the overturn limit)."""
    entries = [
        ObsEntry(range_key, 0.0, max_range),
        ObsEntry("velocity", (-v_max, -w_max), (v_max, w_max)),
        ObsEntry("goal", (0.0, -math.pi), (max_goal_distance, math.pi)),
    ]
    if use_pitch:
        entries.append(ObsEntry("imu", -pitch_range, pitch_range, index=(1,)))
    return entries
