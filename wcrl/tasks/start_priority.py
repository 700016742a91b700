"""Training starts drawn by how often each segment of the track fails (``task.start_sampling=failure``).

Sec. 3.5.1 draws a training start uniformly: a random scenario, a random subgoal of it, a point of the
reference path before that subgoal. Every segment (scenario, subgoal) then gets the same share of the
episodes, however hard it is. On the WST track the lift's entry is one segment of eleven and the band
where evaluation hands it over a quarter of that segment (about 2.5 % of a track-only run's episodes,
0.75 % of the generalist's): the policies learnt every segment but that one. Given the lift's segment
alone (``docs/results/approach/generalist_lift_finetune_5700k``), the generalist learnt it from the
hand-over in under 100k steps, so the segment lacked data, not a skill the sensors cannot carry
(docs/decisions.md "Where the lift is handed over").

``failure`` keeps, per segment, its last ``start_priority_window`` outcomes in training episodes on the
track, whether the segment was the episode's start or was handed over on reaching the previous subgoal, as in
evaluation (1: the chair reached the segment's subgoal; 0: the episode ended on it: crash, stall, step limit),
and draws a segment with probability ``mix / n + (1 - mix) * f_i / sum(f)``, where ``f_i`` is the segment's
failure rate (1 while it has no outcome yet) and ``mix`` is ``start_priority_mix``; when every
segment succeeds the draw is uniform. This is prioritised level replay's idea (Jiang, Grefenstette
and Rocktaschel, 2021) with the failure rate as the score. The start pose within the segment is drawn
as before (:meth:`~wcrl.tasks.navigation.NavigationTask.train_start`). One instance is shared by the
chairs of a batched env; its counts are not checkpointed (a resumed run measures them again, starting
from the uniform draw). Generated buildings and the arena draw their own starts and goals and are not
prioritised.
"""
from __future__ import annotations

import math
from collections import deque

import numpy as np

START_SAMPLING = ("uniform", "failure")


class SegmentPriority:
    """Per-segment outcome counts and the start distribution they give (see the module docstring).
    A segment is any hashable key; :class:`~wcrl.tasks.navigation.NavigationTask` uses
    ``(world name, scenario name, subgoal index)``."""

    def __init__(self, mix: float = 0.5, window: int = 20, report_every: int | None = 200):
        if not (isinstance(mix, (int, float)) and math.isfinite(mix) and 0.0 <= mix <= 1.0):
            raise ValueError(f"task.start_priority_mix must be a number in [0, 1], got {mix!r}")
        if not (isinstance(window, int) and not isinstance(window, bool) and window >= 1):
            raise ValueError(f"task.start_priority_window must be an integer >= 1, got {window!r}")
        self.mix = float(mix)
        self.window = window
        self.report_every = report_every  # print the failure rates every this many outcomes (None: never)
        self._outcomes: dict = {}
        self._recorded = 0

    def failure(self, key) -> float:
        """The segment's failure rate over its last ``window`` attempts (1.0 before its first)."""
        d = self._outcomes.get(key)
        return 1.0 if not d else 1.0 - sum(d) / len(d)

    def probabilities(self, keys) -> np.ndarray:
        """The probability of each of ``keys`` being the next episode's segment."""
        n = len(keys)
        uniform = np.full(n, 1.0 / n)
        f = np.array([self.failure(k) for k in keys])
        total = float(f.sum())
        if total <= 0.0:
            return uniform
        return self.mix * uniform + (1.0 - self.mix) * f / total

    def record(self, key, reached: bool) -> None:
        """One attempt at segment ``key`` (from a training start or handed over) reached its subgoal, or not."""
        d = self._outcomes.get(key)
        if d is None:
            d = self._outcomes[key] = deque(maxlen=self.window)
        d.append(1.0 if reached else 0.0)
        self._recorded += 1
        if self.report_every and self._recorded % self.report_every == 0:
            print(self.report(), flush=True)  # the training log: what the draw favours now

    def report(self) -> str:
        """One line: the outcomes recorded so far and each segment's failure rate."""
        rates = ", ".join(f"{'/'.join(str(p) for p in k[1:]) if isinstance(k, tuple) else k}: {f:.2f}"
                          for k, (_, f) in sorted(self.table().items(), key=lambda kv: str(kv[0])))
        return f"start_sampling=failure after {self._recorded} segment attempts, failure rate per segment: {rates}"

    def table(self) -> dict:
        """{segment: (attempts in the window, failure rate)}: what the draw is using now."""
        return {k: (len(d), self.failure(k)) for k, d in self._outcomes.items()}
