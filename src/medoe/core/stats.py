"""Statistics over runs: mean and 95% confidence interval of the mean (Student's t)."""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

def t_quantile_975(df: float) -> float:
    """The 97.5% quantile of Student's t at ``df`` degrees of freedom (real-valued for Welch's; nan below 1 and
    the normal's 1.959964 at infinity): the one Student t of medoe, scipy's (a dependency of jax; declared)."""
    if not df >= 1:
        return float("nan")
    if df > 1e6:                       # (infinity included)
        return 1.959964
    from scipy import stats
    return float(stats.t.ppf(0.975, df))


def mean_ci95(values: Sequence[float] | np.ndarray, axis: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(mean, half-width of the 95% CI of the mean) along ``axis``; the half-width is 0 for one value."""
    x = np.asarray(values, dtype=np.float64)
    n = x.shape[axis]
    mean = x.mean(axis=axis)
    if n < 2:
        return mean, np.zeros_like(mean)
    sem = x.std(axis=axis, ddof=1) / math.sqrt(n)
    return mean, t_quantile_975(n - 1) * sem
