"""Paired statistics on known answers, and the escape-rate evaluation with planted models."""

import numpy as np
import pytest
import torch

from rope_planning.errors import RopePlanningError
from rope_planning.learning.paired_tests import (bootstrap_rate_ci, bootstrap_ratio_ci, discordant, mcnemar_exact,
                                               sign_flip_test)
from rope_planning.learning.recovery_evaluation import escape_figures, escape_outcomes


def test_mcnemar_exact_matches_the_binomial_tail_by_hand():
    assert mcnemar_exact(10, 2) == pytest.approx(79 / 4096)  # (C(12,10) + C(12,11) + C(12,12)) / 2^12
    assert mcnemar_exact(3, 0) == pytest.approx(1 / 8)
    assert mcnemar_exact(0, 5) == pytest.approx(1.0)
    assert mcnemar_exact(0, 0) == 1.0
    assert mcnemar_exact(5, 5) == pytest.approx(638 / 1024)  # P(X >= 5), X ~ B(10, 1/2)
    with pytest.raises(RopePlanningError):
        mcnemar_exact(-1, 2)


def test_discordant_counts_pairs_where_only_one_succeeded():
    assert discordant([1, 1, 0, 0, 1], [1, 0, 1, 0, 0]) == (2, 1)


def test_sign_flip_test_exact_and_monte_carlo():
    assert sign_flip_test(np.array([1.0, 1.0, 1.0])) == pytest.approx(1 / 8)
    assert sign_flip_test(np.array([1.0, -1.0])) == pytest.approx(3 / 4)  # sums 0, 2, -2, 0 >= 0
    assert sign_flip_test(np.zeros(4)) == 1.0
    # binary differences: the sign-flip test equals the (exact) McNemar p on the discordant pairs
    d = np.array([1.0] * 14 + [-1.0] * 4 + [0.0] * 30)
    assert sign_flip_test(d, n_perm=200000, seed=1) == pytest.approx(mcnemar_exact(14, 4), abs=0.003)


def test_bootstrap_cis_cover_the_estimate_and_shrink_with_n():
    rng = np.random.default_rng(0)
    small, large = rng.random(50) < 0.4, rng.random(1000) < 0.4
    lo, hi = bootstrap_rate_ci(small)
    assert lo < small.mean() < hi
    lo2, hi2 = bootstrap_rate_ci(large)
    assert lo2 < 0.4 < hi2 and hi2 - lo2 < (hi - lo) / 2.5
    assert bootstrap_rate_ci(np.ones(10)) == (1.0, 1.0)
    a, b = np.ones(400), rng.random(400) < 0.5
    rlo, rhi = bootstrap_ratio_ci(a, b)
    assert rlo < 1 / b.mean() < rhi and rlo > 1.6
    with pytest.raises(RopePlanningError):
        bootstrap_ratio_ci(np.ones(3), np.ones(4))


def test_rows_resample_seeds_together():
    x = np.array([[1, 1, 1]] * 5 + [[0, 0, 0]] * 5, dtype=float)  # K = 3 identical seeds
    assert bootstrap_rate_ci(x, seed=3) == bootstrap_rate_ci(x[:, 0], seed=3)


def test_escape_figures_report_rates_ratio_and_mcnemar():
    net = np.array([1] * 12 + [0] * 8, dtype=bool)
    rnd = np.array([1] * 2 + [0] * 10 + [1] * 2 + [0] * 6, dtype=bool)  # discordant: 10 vs 2
    fig = escape_figures({"network": net, "random": rnd})
    assert fig["escape_rate_network"] == 0.6 and fig["escape_rate_random"] == 0.2
    assert fig["ratio_network_random"] == pytest.approx(3.0)
    assert (fig["pairs_network_not_random"], fig["pairs_random_not_network"]) == (10, 2)
    assert fig["mcnemar_p_network_gt_random"] == pytest.approx(79 / 4096)
    assert fig["ratio_network_random_ci_low"] < 3.0 < fig["ratio_network_random_ci_high"]


class ZeroMotion:
    def predict(self, states, actions, obstacles=None):
        return np.asarray(states, dtype=np.float32)


class GripperRight:
    """Accepts a transition iff the predicted gripper has x > `x0`."""

    def __init__(self, x0: float):
        self.x0 = x0

    def p_reliable(self, states, actions, predicted, obstacles):
        return (np.asarray(predicted)[:, 0] > self.x0).astype(float)


class PushRight:
    """Planted recovery network: scores an action by its x displacement."""

    def recovery_probability(self, states, actions, obstacles):
        return np.asarray(actions)[:, 0]


def test_escape_outcomes_with_planted_models(collected):
    torch.set_num_threads(1)
    data = collected("dragging", "free", 1, 1, seed=6)
    task = data.task
    s0, step = data.states[0, 0], task.options.max_step
    clf = GripperRight(float(s0[0]) + 0.25 * step)  # zero motion: stuck at s0; escape: move right
    states, scenes = np.repeat(s0[None], 20, 0), [data.scenes[0]] * 20
    out = escape_outcomes(PushRight(), ZeroMotion(), clf, task, states, scenes, seed=0, n=8)
    assert set(out) == {"network", "random", "model_based"} and all(len(v) == 20 for v in out.values())
    assert out["network"].sum() >= 16 and out["random"].sum() <= 10  # random: about 1 in 3
    assert not np.array_equal(out["model_based"], out["network"])  # flat model scores: first candidate
    ceiling = escape_outcomes(PushRight(), ZeroMotion(), clf, task, states[:4], scenes[:4], seed=0, n=8,
                              choosers=("network", "any_candidate"))
    assert np.all(ceiling["any_candidate"] >= ceiling["network"])  # the best of n is one of the n
    again = escape_outcomes(PushRight(), ZeroMotion(), clf, task, states, scenes, seed=0, n=8)
    assert all(np.array_equal(out[k], again[k]) for k in out)  # seeded
    with pytest.raises(ValueError):
        escape_outcomes(None, ZeroMotion(), clf, task, states, scenes, choosers=("oracle",))
