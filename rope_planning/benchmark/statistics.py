"""Statistics for comparing planners on the same scenes: intervals and paired tests.

scipy.stats is imported inside the functions: it costs about a second, and the benchmark's
worker processes import this package without ever needing it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion; (0, 1) when n == 0."""
    if not 0 <= successes <= n:
        raise ValueError(f"need 0 <= successes <= n, got {successes} of {n}")
    if n == 0:
        return 0.0, 1.0
    from scipy import stats

    z = float(stats.norm.ppf(0.5 + confidence / 2))
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def mcnemar_exact(only_a: int, only_b: int) -> float:
    """Two-sided exact McNemar p-value from the discordant pair counts (a won / b won)."""
    n = only_a + only_b
    if n == 0:
        return 1.0
    from scipy import stats

    return float(stats.binomtest(only_a, n, 0.5).pvalue)


def wilcoxon_paired(a: np.ndarray, b: np.ndarray) -> float:
    """Two-sided Wilcoxon signed-rank p-value of a - b; 1.0 when every difference is zero."""
    diff = np.asarray(a, float) - np.asarray(b, float)
    if diff.size == 0 or not np.any(diff != 0):
        return 1.0
    from scipy import stats

    return float(stats.wilcoxon(diff).pvalue)


@dataclass
class PairedComparison:
    """Method vs baseline on the scenes both were run on."""

    method: str
    baseline: str
    n_pairs: int
    only_method: int  # scenes the method solved and the baseline did not
    only_baseline: int
    mcnemar_p: float
    median_distance_change: float  # median of (method - baseline) final distance, m
    wilcoxon_p: float


def compare_paired(
    method: str,
    baseline: str,
    success_m: np.ndarray,
    success_b: np.ndarray,
    dist_m: np.ndarray,
    dist_b: np.ndarray,
) -> PairedComparison:
    """Inputs are aligned per scene ([n] bools and [n] distances in metres)."""
    success_m, success_b = np.asarray(success_m, bool), np.asarray(success_b, bool)
    only_m = int(np.sum(success_m & ~success_b))
    only_b = int(np.sum(~success_m & success_b))
    finite = np.isfinite(dist_m) & np.isfinite(dist_b)
    diff = np.asarray(dist_m, float)[finite] - np.asarray(dist_b, float)[finite]
    return PairedComparison(
        method=method,
        baseline=baseline,
        n_pairs=int(success_m.size),
        only_method=only_m,
        only_baseline=only_b,
        mcnemar_p=mcnemar_exact(only_m, only_b),
        median_distance_change=float(np.median(diff)) if diff.size else float("nan"),
        wilcoxon_p=wilcoxon_paired(np.asarray(dist_m)[finite], np.asarray(dist_b)[finite]),
    )


def success_curve(distances: np.ndarray, thresholds: np.ndarray) -> np.ndarray:
    """Fraction of trials with final distance <= each threshold; [T]."""
    d = np.asarray(distances, float)
    if d.size == 0:
        return np.zeros(len(thresholds))
    return (d[None, :] <= np.asarray(thresholds, float)[:, None]).mean(axis=1)
