"""Intervals and paired tests against values worked out by hand."""

import numpy as np
import pytest

from rope_planning.benchmark.statistics import (
    compare_paired,
    mcnemar_exact,
    success_curve,
    wilcoxon_paired,
    wilson_interval,
)


@pytest.mark.parametrize(
    ("k", "n", "lo", "hi"),
    [(8, 10, 0.4902, 0.9433), (0, 10, 0.0, 0.2775), (10, 10, 0.7225, 1.0), (50, 100, 0.4038, 0.5962)],
)
def test_wilson_interval_known_values(k, n, lo, hi):
    got = wilson_interval(k, n)
    assert got == pytest.approx((lo, hi), abs=1e-4)


def test_wilson_interval_edge_cases():
    assert wilson_interval(0, 0) == (0.0, 1.0)
    with pytest.raises(ValueError):
        wilson_interval(3, 2)
    narrow, wide = wilson_interval(50, 100, 0.90), wilson_interval(50, 100, 0.99)
    assert wide[0] < narrow[0] and wide[1] > narrow[1]


def test_mcnemar_exact_binomial():
    assert mcnemar_exact(5, 0) == pytest.approx(2 * 0.5**5)
    assert mcnemar_exact(6, 1) == pytest.approx(2 * (1 + 7) / 2**7)
    assert mcnemar_exact(3, 3) == pytest.approx(1.0)
    assert mcnemar_exact(0, 0) == 1.0


def test_wilcoxon_paired():
    a = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    assert wilcoxon_paired(a + np.array([1, 2, 3, 4, 5]), a) == pytest.approx(2 / 2**5)  # exact, all positive
    assert wilcoxon_paired(a, a) == 1.0


def test_compare_paired_counts_discordant_scenes():
    sm = np.array([1, 1, 1, 0, 0, 1], bool)
    sb = np.array([1, 0, 0, 0, 1, 0], bool)
    dm = np.array([0.01, 0.02, 0.03, 0.2, 0.1, 0.04])
    db = dm + np.array([0.0, 0.1, 0.1, 0.0, -0.06, 0.1])
    c = compare_paired("m", "b", sm, sb, dm, db)
    assert (c.n_pairs, c.only_method, c.only_baseline) == (6, 3, 1)
    assert c.mcnemar_p == pytest.approx(mcnemar_exact(3, 1))
    assert c.median_distance_change == pytest.approx(-0.05)


def test_success_curve_is_the_empirical_cdf():
    d = np.array([0.0, 0.04, 0.05, 0.1, 0.3])
    assert success_curve(d, np.array([0.0, 0.05, 0.099, 0.25])).tolist() == [0.2, 0.6, 0.6, 0.8]
