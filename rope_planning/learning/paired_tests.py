"""Statistics of paired binary outcomes (two choosers run from the same states): bootstrap CIs of
rates and of their ratio, the exact McNemar test and a paired sign-flip permutation test, both
one-sided (first > second)."""

from __future__ import annotations

import numpy as np
from scipy.stats import binom

from rope_planning.errors import RopePlanningError


def _rows(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.ndim not in (1, 2) or len(x) == 0:
        raise RopePlanningError(f"outcomes must be a non-empty [N] or [N, K] array, got shape {x.shape}")
    return x.reshape(len(x), -1)


def _resampled_rows(n: int, n_boot: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, n, size=(n_boot, n))


def bootstrap_rate_ci(x: np.ndarray, n_boot: int = 10000, seed: int = 0,
                      level: float = 0.95) -> tuple[float, float]:
    """Percentile bootstrap CI of the mean of `x` [N] (or [N, K]: rows, e.g. states, are resampled
    with their K columns, e.g. seeds, kept together)."""
    x = _rows(x)
    means = x[_resampled_rows(len(x), n_boot, seed)].mean(axis=(1, 2))
    lo, hi = np.quantile(means, [(1 - level) / 2, (1 + level) / 2], method="inverted_cdf")
    return float(lo), float(hi)


def bootstrap_ratio_ci(a: np.ndarray, b: np.ndarray, n_boot: int = 10000, seed: int = 0,
                       level: float = 0.95) -> tuple[float, float]:
    """Paired percentile bootstrap CI of mean(a) / mean(b) for `a`, `b` [N] or [N, K] measured on
    the same N rows (resampled together); a resample with mean(b) = 0 gives inf."""
    a, b = _rows(a), _rows(b)
    if a.shape != b.shape:
        raise RopePlanningError(f"paired outcomes must have one shape, got {a.shape} and {b.shape}")
    idx = _resampled_rows(len(a), n_boot, seed)
    num, den = a[idx].mean(axis=(1, 2)), b[idx].mean(axis=(1, 2))
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(den > 0, num / np.where(den > 0, den, 1.0), np.where(num > 0, np.inf, np.nan))
    ratio = ratio[~np.isnan(ratio)]
    if ratio.size == 0:
        return float("nan"), float("nan")
    lo, hi = np.quantile(ratio, [(1 - level) / 2, (1 + level) / 2], method="inverted_cdf")
    return float(lo), float(hi)


def mcnemar_exact(b: int, c: int) -> float:
    """One-sided exact McNemar p-value for H1 "first > second": `b` pairs where only the first
    succeeded, `c` where only the second did; P(X >= b) for X ~ Binomial(b + c, 1/2)."""
    if b < 0 or c < 0:
        raise RopePlanningError(f"discordant counts must be >= 0, got {b}, {c}")
    if b + c == 0:
        return 1.0
    return float(binom.sf(b - 1, b + c, 0.5))


def discordant(first: np.ndarray, second: np.ndarray) -> tuple[int, int]:
    """(first only, second only) success counts of paired booleans [N]."""
    first, second = np.asarray(first, bool), np.asarray(second, bool)
    return int((first & ~second).sum()), int((~first & second).sum())


def sign_flip_test(diff: np.ndarray, n_perm: int = 100000, seed: int = 0) -> float:
    """One-sided paired permutation p-value for H1 "mean(diff) > 0", `diff` [N] per-unit paired
    differences: signs flipped at random under H0; exact enumeration when N <= 16."""
    d = np.asarray(diff, dtype=float).ravel()
    d = d[d != 0]
    if d.size == 0:
        return 1.0
    observed = d.sum()
    if d.size <= 16:
        signs = 1 - 2 * ((np.arange(2 ** d.size)[:, None] >> np.arange(d.size)) & 1)
        return float(np.mean(signs @ d >= observed - 1e-12))
    rng = np.random.default_rng(seed)
    hits = 0
    for start in range(0, n_perm, 10000):
        signs = rng.choice([-1.0, 1.0], size=(min(10000, n_perm - start), d.size))
        hits += int((signs @ d >= observed - 1e-12).sum())
    return float((hits + 1) / (n_perm + 1))
