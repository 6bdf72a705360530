"""Platt calibration of the reliability classifier: fit, folding into the weights, reliability bins."""

import numpy as np
import pytest
import torch

from rope_planning.learning.calibration import calibrate, fit_platt, fold_platt, reliability_bins, uncalibrated_logits
from rope_planning.learning.metrics import expected_calibration_error
from rope_planning.models.classifier import LearnedClassifier
from rope_planning.models.config import ClassifierConfig
from rope_planning.models.fast_classifier import fast_classifier
from rope_planning.scenes import generate_scene
from rope_planning.tasks import make_task


def test_platt_recovers_a_known_scaling():
    rng = np.random.default_rng(0)
    z = rng.normal(0.0, 3.0, 200_000)
    y = rng.random(z.size) < 1 / (1 + np.exp(-(0.5 * z - 1.0)))
    a, b = fit_platt(z, y)
    assert a == pytest.approx(0.5, abs=0.02) and b == pytest.approx(-1.0, abs=0.03)
    assert fit_platt(z[:10], np.ones(10)) == (1.0, 0.0)  # one class: nothing to fit


def test_platt_undoes_a_class_weight_shift():
    rng = np.random.default_rng(1)
    true = rng.normal(0.0, 2.0, 50_000)
    y = rng.random(true.size) < 1 / (1 + np.exp(-true))
    shifted = true - np.log(3.0)  # what pos_weight = 1/3 does to the logit
    p_before = 1 / (1 + np.exp(-shifted))
    a, b = fit_platt(shifted, y)
    p_after = 1 / (1 + np.exp(-(a * shifted + b)))
    assert expected_calibration_error(y, p_before) > 0.1
    assert expected_calibration_error(y, p_after) < 0.01


def tiny(task, seed=0):
    clf = LearnedClassifier(task, ClassifierConfig(hidden=[16, 8], use_disagreement=False), threshold=0.05)
    gen = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in clf.net.parameters():
            p.copy_(torch.randn(p.shape, generator=gen) * 0.3)
    return clf


@pytest.mark.parametrize("task_name", ["dragging", "dual"])
def test_folded_scaling_reaches_the_torch_path_and_the_numpy_twin(task_name):
    task = make_task(task_name)
    scene = generate_scene(task, "cluttered", seed=3)
    rng = np.random.default_rng(2)
    s = scene.start[None] + rng.normal(0, 0.03, (32, task.state_dim))
    pred = s + rng.normal(0, 0.02, s.shape)
    a_ = task.clip_action(np.stack([task.sample_action(rng) for _ in range(32)]))
    clf = tiny(task)
    z0 = np.log(clf.p_reliable(s, a_, pred, scene.obstacles)) - np.log1p(-clf.p_reliable(s, a_, pred, scene.obstacles))
    clf.calibration = {"a": 0.4, "b": 0.7}
    fold_platt(clf.net.mlp, 0.4, 0.7)
    p = clf.p_reliable(s, a_, pred, scene.obstacles)
    np.testing.assert_allclose(np.log(p) - np.log1p(-p), 0.4 * z0 + 0.7, atol=1e-4)
    np.testing.assert_allclose(uncalibrated_logits(clf, np.log(p) - np.log1p(-p)), z0, atol=1e-4)
    np.testing.assert_allclose(fast_classifier(clf).p_reliable(s, a_, pred, scene.obstacles), p, atol=1e-5)


def test_calibrate_lowers_validation_nll_and_records_it():
    task = make_task("dragging")
    clf = tiny(task)
    rng = np.random.default_rng(3)
    z = rng.normal(0, 2, 5000)
    y = rng.random(z.size) < 1 / (1 + np.exp(-(z + 1.5)))
    cal = calibrate(clf, z, y)
    assert cal["val_nll_after"] < cal["val_nll_before"] and cal["val_ece_after"] < 0.02 < cal["val_ece_before"]
    assert cal["b"] == pytest.approx(1.5, abs=0.15) and clf.calibration is cal


def test_reliability_bins_count_and_frequency():
    p = np.array([0.05, 0.05, 0.55, 0.95, 0.99, 1.0])
    y = np.array([0, 1, 1, 1, 1, 0])
    r = reliability_bins(y, p)
    assert r["count"] == [2, 0, 0, 0, 0, 1, 0, 0, 0, 3]
    assert r["observed"][0] == 0.5 and r["observed"][9] == pytest.approx(2 / 3)
    assert r["mean_predicted"][5] == pytest.approx(0.55) and np.isnan(r["observed"][1])


def test_folding_leaves_the_log_error_output_alone():
    task = make_task("dragging")
    clf = LearnedClassifier(task, ClassifierConfig(hidden=[8], error_weight=1.0, use_disagreement=False), 0.05)
    x = torch.randn(1, 5, clf.net.mlp._layers[0][0].shape[1])
    before = clf.net.mlp(x).detach().clone()
    fold_platt(clf.net.mlp, 2.0, -1.0)
    after = clf.net.mlp(x).detach()
    torch.testing.assert_close(after[..., 0], 2.0 * before[..., 0] - 1.0)
    torch.testing.assert_close(after[..., 1], before[..., 1])
