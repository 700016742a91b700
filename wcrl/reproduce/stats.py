"""Interval estimates for the rates of the generated tables.

Every rate a table shows (full success, goal success, crash rate, the SR / CR of Chapter 4) comes
with its 95 % Wilson score interval (Wilson 1927): for ``k`` successes in ``n`` trials,

    (p + z^2 / 2n  +-  z sqrt(p (1 - p) / n + z^2 / 4n^2)) / (1 + z^2 / n),   p = k / n.

Unlike the normal approximation it stays inside [0, 1] and is not empty at 0 % or 100 %
(8 / 10 -> [0.490, 0.943], 0 / 10 -> [0, 0.278]). The trials are episodes, or for goal success
(reached subgoals / subgoals) the goals: the episodes' subgoals pooled. The spread over training
seeds is the mean and the sample standard deviation (``ddof=1``) of the seeds' values. A mean that
is no rate (e.g. the clearance of Fig. 4.7) carries the normal 95 % interval of the mean over its
trials, ``mean +- z s / sqrt(n)`` (:func:`mean_ci`).
"""
from __future__ import annotations

import math
from typing import Iterable


def wilson(successes: float, n: float, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval ``(lo, hi)`` of ``successes`` out of ``n`` (``z=1.96``: 95 %).

    ``n == 0`` gives the whole of ``(0.0, 1.0)`` (nothing observed)."""
    if n < 0 or successes < 0 or successes > n:
        raise ValueError(f"wilson: need 0 <= successes <= n, got {successes} of {n}")
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    z2 = z * z
    den = 1.0 + z2 / n
    centre = (p + z2 / (2 * n)) / den
    half = z * math.sqrt(p * (1.0 - p) / n + z2 / (4 * n * n)) / den
    return max(0.0, centre - half), min(1.0, centre + half)


def count(rate: float, n: int) -> int:
    """The number of successes behind a rate measured over ``n`` trials (``round(rate * n)``)."""
    return int(round(float(rate) * n))


def is_missing(v) -> bool:
    return v is None or (isinstance(v, float) and math.isnan(v))


def pct(v, digits: int = 1) -> str:
    """``0.88`` -> ``"88.0 %"`` (``-`` for None / NaN)."""
    return "-" if is_missing(v) else f"{100 * v:.{digits}f} %"


def rate_ci(successes: float, n: float, digits: int = 1) -> str:
    """``"88.0 % [80.2, 93.0]"``: the rate and its 95 % Wilson interval, in percent."""
    if not n:
        return "-"
    lo, hi = wilson(successes, n)
    return f"{100 * successes / n:.{digits}f} % [{100 * lo:.{digits}f}, {100 * hi:.{digits}f}]"


def frac_ci(successes: float, n: float, digits: int = 2) -> str:
    """``"0.12 [0.07, 0.20]"``: a rate and its Wilson interval as fractions (a count per episode
    that is at most one, e.g. collisions per episode when a collision ends the episode)."""
    if not n:
        return "-"
    lo, hi = wilson(successes, n)
    return f"{successes / n:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def mean_std(values: Iterable[float]) -> tuple[float, float, int]:
    """``(mean, sample std, n)`` of ``values`` (std NaN for a single value, both NaN for none)."""
    vals = [float(v) for v in values if not is_missing(v)]
    n = len(vals)
    if n == 0:
        return float("nan"), float("nan"), 0
    m = sum(vals) / n
    s = math.sqrt(sum((v - m) ** 2 for v in vals) / (n - 1)) if n > 1 else float("nan")
    return m, s, n


def mean_ci(values: Iterable[float], z: float = 1.96) -> tuple[float, float, float]:
    """``(mean, lo, hi)``: the mean of ``values`` and its normal interval ``mean +- z s / sqrt(n)``
    (``z=1.96``: 95 %); all NaN for no value, the whole real line for a single one."""
    m, s, n = mean_std(values)
    if n == 0:
        return m, m, m
    half = z * s / math.sqrt(n) if n > 1 else math.inf
    return m, m - half, m + half


def pct_spread(values: Iterable[float], digits: int = 1) -> str:
    """``"85.0 ± 5.0 % (n=3)"``: mean ± sample std over seeds, in percent."""
    m, s, n = mean_std(values)
    if n == 0:
        return "-"
    sd = "-" if math.isnan(s) else f"{100 * s:.{digits}f}"
    return f"{100 * m:.{digits}f} ± {sd} % (n={n})"
