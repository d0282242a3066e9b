"""The study's intervals: Wilson for fractions, Student t for means (90 % by default)."""

from __future__ import annotations

import math

import numpy as np

Z90 = 1.6448536269514722  # two-sided 90 %


def wilson(successes: int, n: int, z: float = Z90) -> tuple[float, float, float]:
    """Fraction with a Wilson score interval (90 % by default)."""
    if n == 0:
        return float("nan"), float("nan"), float("nan")
    p = successes / n
    den = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return p, max(0.0, centre - half), min(1.0, centre + half)


def mean_interval(x, level: float = 0.90) -> tuple[float, float, float]:
    """Mean with a Student-t interval over independent replicates."""
    from scipy import stats

    x = np.asarray(x, np.float64)
    x = x[np.isfinite(x)]
    if len(x) == 0:
        return float("nan"), float("nan"), float("nan")
    m = float(x.mean())
    if len(x) < 2:
        return m, float("nan"), float("nan")
    half = stats.t.ppf(0.5 + level / 2, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x))
    return m, m - half, m + half
