"""Evaluation metrics on cases with a known answer."""

import numpy as np
import pytest

from rope_planning.learning.metrics import (auroc, binary_metrics, classification_report,
                                          expected_calibration_error, gaussian_nll, sigma_coverage)


def test_auroc_perfect_inverted_and_uninformative():
    y = np.array([0, 0, 1, 1, 0, 1])
    s = np.array([0.1, 0.2, 0.8, 0.9, 0.3, 0.7])
    assert auroc(y, s) == 1.0
    assert auroc(y, -s) == 0.0
    assert auroc(y, np.ones(6)) == 0.5  # all ties
    assert np.isnan(auroc(np.ones(4), np.arange(4)))


def test_auroc_matches_pair_counting():
    rng = np.random.default_rng(0)
    y = rng.random(200) < 0.3
    s = rng.normal(size=200) + y
    pairs = [(a > b) + 0.5 * (a == b) for a in s[y] for b in s[~y]]
    assert auroc(y, s) == pytest.approx(np.mean(pairs))


def test_binary_metrics_known_confusion_matrix():
    y = np.array([1, 1, 1, 1, 0, 0, 0, 0, 0, 0])
    p = np.array([1, 1, 1, 0, 1, 0, 0, 0, 0, 0])  # tp 3, fn 1, fp 1, tn 5
    m = binary_metrics(y, p)
    assert m["accuracy"] == pytest.approx(0.8)
    assert m["precision"] == pytest.approx(0.75)
    assert m["recall"] == pytest.approx(0.75)
    assert m["balanced_accuracy"] == pytest.approx((0.75 + 5 / 6) / 2)


def test_ece_zero_when_calibrated_and_known_when_overconfident():
    rng = np.random.default_rng(1)
    p = rng.random(200_000)
    y = rng.random(p.size) < p
    assert expected_calibration_error(y, p) < 0.01
    assert expected_calibration_error(np.zeros(100), np.full(100, 0.9)) == pytest.approx(0.9)
    assert expected_calibration_error(np.r_[np.ones(70), np.zeros(30)], np.full(100, 0.7)) == pytest.approx(0.0)


def test_gaussian_calibration_and_nll_of_a_known_gaussian():
    rng = np.random.default_rng(2)
    sigma = 0.03
    e = rng.normal(0.0, sigma, 400_000)
    var = np.full_like(e, sigma ** 2)
    assert sigma_coverage(e, var, 1.0) == pytest.approx(0.6827, abs=0.005)
    assert sigma_coverage(e, var, 2.0) == pytest.approx(0.9545, abs=0.003)
    assert gaussian_nll(e, var) == pytest.approx(0.5 * np.log(2 * np.pi * sigma ** 2) + 0.5, abs=0.01)
    # twice too confident: only ~38 % inside the claimed 1 sigma
    assert sigma_coverage(e, var / 4, 1.0) == pytest.approx(0.3829, abs=0.005)


def test_classification_report_keys():
    r = classification_report(np.array([0, 1, 1, 0]), np.array([0.2, 0.9, 0.6, 0.4]))
    assert r["accuracy"] == 1.0 and r["auroc"] == 1.0 and r["n"] == 4
