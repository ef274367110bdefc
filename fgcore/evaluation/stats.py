"""Success-rate statistics: Wilson intervals and the paper's omni/best aggregates.

s_omni (paper Sec. IV-A): per category, the mean over objects of (successes / valid grasps);
s_best: the share of objects whose top-ranked grasp succeeds. Intervals are 95% Wilson score
intervals; for s_omni (a mean of per-object rates) the interval is the Wilson interval of the
pooled count when one object is scored, else a normal interval over objects widened to cover the
per-object sampling error (documented in docs/evaluation.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

Z95 = 1.959963984540054


def wilson(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """95% Wilson score interval (lo, hi) for ``successes`` out of ``n``; (0, 1) when n = 0."""
    if n <= 0:
        return 0.0, 1.0
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    # The bounds at p = 0 and p = 1 are 0 and 1 exactly; computed, they miss by an ulp (0/3 gave
    # lo 5.6e-17, 10/10 hi 0.9999999999999999), which put the rate outside its own interval.
    lo = 0.0 if successes <= 0 else max(0.0, centre - half)
    hi = 1.0 if successes >= n else min(1.0, centre + half)
    return lo, hi


@dataclass(frozen=True)
class Rate:
    """A success rate with its 95% interval and the counts behind it."""

    value: float
    lo: float
    hi: float
    n: int

    def as_dict(self) -> dict:
        return {"value": self.value, "lo": self.lo, "hi": self.hi, "n": self.n}


def binomial_rate(successes: int, n: int) -> Rate:
    """A plain success rate with its Wilson interval (NaN value when n = 0)."""
    lo, hi = wilson(successes, n)
    return Rate(successes / n if n else float("nan"), lo, hi, int(n))


def mean_of_rates(successes: np.ndarray, trials: np.ndarray, empty_as_zero: bool = False) -> Rate:
    """s_omni: the mean over objects of per-object rates, with a 95% interval.

    Parameters
    ----------
    successes, trials : (M,) per-object counts of successful and scored grasps.
    empty_as_zero : objects with no scored grasp count as rate 0 (a method that produced no grasp
        for an object failed on it); otherwise they are skipped.

    The interval combines the spread across objects (normal, standard error of the mean) with
    each object's own Wilson half-width (root-sum-square, divided by M): conservative when the
    per-object rates come from a sample of that object's grasps.
    """
    s = np.asarray(successes, dtype=np.float64)
    n = np.asarray(trials, dtype=np.float64)
    if not empty_as_zero:
        keep = n > 0
        s, n = s[keep], n[keep]
    m = len(n)
    if m == 0:
        return Rate(float("nan"), 0.0, 1.0, 0)
    rates = np.where(n > 0, s / np.maximum(n, 1), 0.0)
    mean = float(rates.mean())
    if m == 1 and n[0] > 0:
        lo, hi = wilson(int(s[0]), int(n[0]))
        return Rate(mean, lo, hi, 1)
    if m == 1:
        return Rate(mean, 0.0, 0.0, 1)
    half_obj = np.array([0.5 * (w[1] - w[0]) if b > 0 else 0.0 for w, b in ((wilson(int(a), int(b)), b) for a, b in zip(s, n))])
    se_between = rates.std(ddof=1) / math.sqrt(m)
    half = math.sqrt((Z95 * se_between) ** 2 + float(np.sum(half_obj**2)) / m**2)
    return Rate(mean, max(0.0, mean - half), min(1.0, mean + half), m)


def mean_of_category_rates(rates: list[Rate]) -> Rate:
    """The plain mean over categories of their rates (the paper's "avg"), with a 95% interval.

    The categories' objects are disjoint samples, so the mean's half-width is the root-sum-square
    of the categories' half-widths divided by their number (each half-width taken as half its
    interval's length: a symmetric approximation of Wilson intervals). Categories with a NaN rate
    are skipped; ``n`` is the number of categories averaged.
    """
    keep = [r for r in rates if np.isfinite(r.value)]
    if not keep:
        return Rate(float("nan"), 0.0, 1.0, 0)
    mean = float(np.mean([r.value for r in keep]))
    half = math.sqrt(sum((0.5 * (r.hi - r.lo)) ** 2 for r in keep)) / len(keep)
    return Rate(mean, max(0.0, mean - half), min(1.0, mean + half), len(keep))
