"""Trajectory (cluster) bootstrap on cases with a known answer."""

import numpy as np
import pytest

from rope_planning.learning.bootstrap import (TrajectoryBootstrap, interval, resample_weights, trajectory_index,
                                            weighted_auroc, weighted_binary, weighted_ece, weighted_rate)
from rope_planning.learning.metrics import auroc, binary_metrics, expected_calibration_error


def sample(seed=0, trajectories=40, per=7):
    rng = np.random.default_rng(seed)
    groups = np.repeat(rng.permutation(1000)[:trajectories], per)  # arbitrary ids, not 0..T-1
    y = rng.random(groups.size) < 0.6
    s = np.round(rng.normal(size=groups.size) + y, 1)  # rounded: ties
    return groups, y, s


def test_unit_weights_give_the_plain_statistics():
    groups, y, s = sample()
    index, t = trajectory_index(groups)
    ones = np.ones((1, t))
    p = 1 / (1 + np.exp(-s))
    assert weighted_auroc(y, s, index, ones)[0] == pytest.approx(auroc(y, s))
    assert weighted_ece(y, p, index, ones)[0] == pytest.approx(expected_calibration_error(y, p))
    for k, v in weighted_binary(y, s > 0.5, index, ones).items():
        assert v[0] == pytest.approx(binary_metrics(y, s > 0.5)[k])
    assert weighted_rate(y, index, ones)[0] == pytest.approx(y.mean())


def test_weights_equal_materialised_resamples():
    groups, y, s = sample(1)
    index, t = trajectory_index(groups)
    w = resample_weights(t, 5, seed=3)
    assert np.all(w.sum(1) == t)
    for r in range(5):
        rows = np.concatenate([np.repeat(np.nonzero(index == g)[0], int(c)) for g, c in enumerate(w[r])])
        assert weighted_auroc(y, s, index, w[r:r + 1])[0] == pytest.approx(auroc(y[rows], s[rows]))
        assert weighted_binary(y, s > 0, index, w[r:r + 1])["precision"][0] == pytest.approx(
            binary_metrics(y[rows], s[rows] > 0)["precision"])


def test_interval_of_a_mean_matches_the_normal_approximation():
    rng = np.random.default_rng(4)
    groups = np.arange(400)
    success = rng.random(400) < 0.3
    boot = TrajectoryBootstrap(success, groups, n_resamples=4000, seed=0)
    lo, hi = interval(weighted_rate(success, boot.index, boot.weights))
    half = 1.96 * np.sqrt(success.mean() * (1 - success.mean()) / 400)
    assert (hi - lo) / 2 == pytest.approx(half, rel=0.1)
    assert lo < success.mean() < hi


def test_correlated_transitions_do_not_narrow_the_interval():
    rng = np.random.default_rng(5)
    y1 = rng.random(100) < 0.5
    s1 = rng.normal(size=100) + y1
    copies = 10  # each trajectory's transitions are exact copies: no more information than one
    one = TrajectoryBootstrap(y1, np.arange(100), 2000, seed=1)
    many = TrajectoryBootstrap(np.repeat(y1, copies), np.repeat(np.arange(100), copies), 2000, seed=1)
    w_one = np.diff(interval(one.auroc(s1)))[0]
    w_many = np.diff(interval(many.auroc(np.repeat(s1, copies))))[0]
    assert w_many == pytest.approx(w_one, rel=1e-9)  # same resamples of the same trajectories
    naive = TrajectoryBootstrap(np.repeat(y1, copies), np.arange(100 * copies), 2000, seed=1)
    assert np.diff(interval(naive.auroc(np.repeat(s1, copies))))[0] < 0.5 * w_one


def test_paired_difference_excludes_zero_only_for_a_real_gap():
    rng = np.random.default_rng(6)
    groups = np.repeat(np.arange(60), 5)
    y = rng.random(300) < 0.5
    noise = rng.normal(size=300)
    boot = TrajectoryBootstrap(y, groups, 1000, seed=0)
    good, bad = y + 0.5 * noise, y + 3.0 * noise
    gap = boot.paired(boot.auroc(good), boot.auroc(bad), auroc(y, good) - auroc(y, bad))
    assert gap["ci"][0] > 0 and gap["ci"][0] < gap["difference"] < gap["ci"][1]
    same = boot.paired(boot.auroc(good), boot.auroc(good), 0.0)
    assert same["ci"] == [0.0, 0.0]


def test_single_class_resamples_are_nan_and_ignored():
    y = np.array([True, True, False])
    index, t = trajectory_index(np.array([0, 1, 2]))
    w = np.array([[3.0, 0.0, 0.0], [1.0, 1.0, 1.0]])
    out = weighted_auroc(y, np.array([0.9, 0.8, 0.1]), index, w)
    assert np.isnan(out[0]) and out[1] == 1.0
    assert interval(out) == [1.0, 1.0]
    with pytest.raises(ValueError, match="labels"):
        TrajectoryBootstrap(y, np.arange(4))
