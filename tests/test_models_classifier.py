"""Reliability labels, environment encodings, classifier training/evaluation, recovery labels."""

import numpy as np
import pytest
import torch

from rope_planning.errors import RopePlanningError

from rope_planning.geometry import Obstacle, scene_sdf
from rope_planning.learning.classifier_evaluation import clearance_figures, evaluate_classifier, true_clearance
from rope_planning.learning.classifier_training import train_classifier
from rope_planning.learning.recovery_labels import true_recovery_probability
from rope_planning.learning.recovery_training import evaluate_recovery, train_recovery
from rope_planning.learning.reliability_labels import LabeledTransitions, balance, label_transitions, rope_error
from rope_planning.models.classifier import load_classifier
from rope_planning.models.config import load_config
from rope_planning.models.fast_classifier import fast_classifier
from rope_planning.models.features import occupancy_features, primitive_arrays, sdf_features
from rope_planning.models.interfaces import ReliabilityClassifier, RecoveryModel
from rope_planning.scenes import generate_scene
from rope_planning.tasks import make_task

TINY = ["hidden=[16]", "train.max_epochs=3", "train.batch_size=16"]


class ZeroMotion:
    """Planted dynamics: predicts that nothing moves (disagreement = 1e-3 m^2)."""

    task_name = "dragging"
    dataset_id = "planted"

    def predict(self, states, actions, obstacles=None):
        return np.asarray(states, dtype=np.float32)

    def predict_with_uncertainty(self, states, actions, obstacles=None):
        return self.predict(states, actions), np.full(len(states), 1e-3)


class GripperSide:
    """Planted classifier: reliable iff the predicted gripper has x > 0."""

    task_name = "dragging"

    def p_reliable(self, states, actions, predicted, obstacles):
        return (np.asarray(predicted)[:, 0] > 0).astype(float)


@pytest.fixture(scope="module")
def cluttered(collected):
    torch.set_num_threads(1)
    return collected("dragging", "cluttered", 10, 5, seed=5)


@pytest.fixture(scope="module")
def median_threshold(cluttered):
    moves = rope_error(cluttered.task, cluttered.states[:, 1:], cluttered.states[:, :-1])
    return float(np.median(moves))


def test_labels_of_a_zero_motion_model_are_the_true_motions(cluttered, median_threshold):
    lt = label_transitions(ZeroMotion(), cluttered, median_threshold, horizon=1)
    moves = rope_error(cluttered.task, cluttered.states[:, 1:], cluttered.states[:, :-1])
    np.testing.assert_allclose(lt.error, moves.T.ravel(), rtol=1e-5)  # ordered by step, then trajectory
    np.testing.assert_array_equal(lt.label, moves.T.ravel() < median_threshold)
    # horizon 2: the second transition of a window is kept only if its start (after one step) agrees
    lt2 = label_transitions(ZeroMotion(), cluttered, median_threshold, horizon=2)
    assert len(lt2) == len(lt) + int((moves[:, :-1] < median_threshold).sum())
    assert not lt.step.any() and (lt2.step == 1).sum() == len(lt2) - len(lt)
    # a chained step starts from the zero-motion prediction s_k: its error is the two-step move
    two = rope_error(cluttered.task, cluttered.states[:, 2:], cluttered.states[:, :-2])
    kept = moves[:, :-1] < median_threshold
    np.testing.assert_allclose(np.sort(lt2.error[lt2.step == 1]), np.sort(two[kept]), rtol=1e-5)
    # window_start: the trajectory time of each window's true start state
    first = lt2.step == 0
    np.testing.assert_allclose(lt2.states[first], cluttered.states[lt2.trajectory[first], lt2.window_start[first]])
    np.testing.assert_allclose(lt2.true_next, cluttered.states[lt2.trajectory, lt2.window_start + lt2.step + 1])
    assert lt2.subset(np.arange(3)).window_start.tolist() == lt2.window_start[:3].tolist()


def test_balance_gives_equal_classes():
    labels = np.r_[np.ones(10, bool), np.zeros(90, bool)]
    idx = balance(labels, np.random.default_rng(0))
    assert labels[idx].sum() == 10 and len(idx) == 20
    assert len(balance(labels, np.random.default_rng(0), cap=8)) == 8


def test_fast_sdf_matches_geometry_sdf_for_every_primitive():
    task = make_task("dual")
    obstacles = [Obstacle("box", [1, 0, 1], [0.1, 0.05, 0.2], 0.7), Obstacle("cylinder", [0.8, 0.2, 0.5], [0.03, 0.5]),
                 Obstacle("hook", [0.9, -0.3, 0.45], [0.1, 0.45, 0.012], -1.2)]
    q = np.random.default_rng(0).uniform([0.5, -0.6, 0.2], [1.3, 0.6, 1.3], (5000, 3))
    np.testing.assert_allclose(primitive_arrays(obstacles).sdf(q, 0.2), scene_sdf(q, obstacles, 0.2), atol=1e-5)
    f = sdf_features(task, q[:27].reshape(1, 81), obstacles, gradient=True)
    assert f.shape == (1, 4 * 27)


def test_occupancy_grid_marks_obstacle_and_rope(cluttered):
    task = cluttered.task
    s = cluttered.states[:2, 0]
    box = Obstacle("box", list(task.rope_points(s[0]).mean(0) + [0, 0, 0.02]), [0.05, 0.05, 0.05])
    grid = occupancy_features(task, s, s, [box], [16, 16, 4], 0.03)
    assert grid.shape == (2, 3, 16, 16, 4)
    assert grid[0, 0].sum() > 0 and grid[:, 1].sum() > 0
    np.testing.assert_array_equal(grid[:, 1], grid[:, 2])


@pytest.mark.parametrize("preset", ["classifier", "classifier_grid"])
def test_classifier_trains_evaluates_and_round_trips(cluttered, median_threshold, preset, tmp_path):
    overrides = TINY + [f"threshold={median_threshold}", "label_horizon=1"]
    if preset == "classifier_grid":
        overrides += ["grid_shape=[8,8,4]", "conv_channels=[4]"]
    clf, result, stats = train_classifier(ZeroMotion(), cluttered, load_config("classifier", preset, overrides),
                                          tmp_path / "run", progress=False)
    assert isinstance(clf, ReliabilityClassifier) and np.isfinite(result.best_val_loss)
    assert 0.2 < stats["positive_fraction"] < 0.8
    with pytest.raises(RopePlanningError, match="disagreement"):  # needs its dynamics or the disagreement
        load_classifier(tmp_path / "run", cluttered.task).p_reliable(cluttered.states[:1, 0], cluttered.actions[:1, 0],
                                                                      cluttered.states[:1, 0], [])
    loaded = load_classifier(tmp_path / "run", cluttered.task, ZeroMotion())
    s, a = cluttered.states[:3, 0], cluttered.actions[:3, 0]
    np.testing.assert_allclose(loaded.p_reliable(s, a, s, cluttered.scenes[0].obstacles),
                               clf.p_reliable(s, a, s, cluttered.scenes[0].obstacles), rtol=1e-5)
    figs = evaluate_classifier(loaded, ZeroMotion(), cluttered, cluttered)
    assert figs["held_out_split"]
    for name in ("ensemble_disagreement", "collision_check", "nearest_neighbour"):
        assert 0.0 <= figs["baselines"][name]["accuracy"] <= 1.0
    assert 0.0 <= figs["classifier"]["auroc"] <= 1.0 and figs["seconds_per_query_batch1"] > 0
    assert loaded.calibration == clf.calibration and clf.calibration["fit_examples"] == stats["val_examples"]
    boot = figs["bootstrap"]
    lo, hi = boot["classifier"]["auroc"]
    assert lo <= figs["classifier"]["auroc"] <= hi and boot["trajectories"] == figs["trajectories"]
    diff = boot["paired_difference"]["ensemble_disagreement"]["auroc"]
    assert diff["difference"] == pytest.approx(
        figs["classifier"]["auroc"] - figs["baselines"]["ensemble_disagreement"]["auroc"])
    assert set(boot["paired_difference"]) == {"ensemble_disagreement", "collision_check", "nearest_neighbour"}
    steps = figs["by_window_step"]  # label_horizon=1: every window is one step from the true state
    assert steps["first_step"]["n"] == figs["classifier"]["n"] and steps["chained"]["n"] == 0
    assert steps["first_step"]["classifier_auroc"] == pytest.approx(figs["classifier"]["auroc"])
    bins = figs["by_clearance"]  # the three clearance bins partition the transitions
    assert set(bins) == {"contact", "near", "free"}
    assert sum(b["n"] for b in bins.values()) == figs["classifier"]["n"]
    assert sum(b["n"] * b["positive_fraction"] for b in bins.values() if b["n"]) == pytest.approx(
        figs["classifier"]["n"] * figs["classifier"]["positive_fraction"])


def test_members_and_log_error_output_train_and_keep_the_twin_exact(cluttered, median_threshold):
    overrides = TINY + [f"threshold={median_threshold}", "label_horizon=2", "members=2", "error_weight=0.5",
                        "contact_features=true"]
    clf, _, stats = train_classifier(ZeroMotion(), cluttered, load_config("classifier", "classifier", overrides),
                                     progress=False)
    s, a = cluttered.states[:8, 1], cluttered.actions[:8, 1]
    vec, _ = clf.features(s, a, s, cluttered.scenes[0].obstacles, np.full(8, 1e-3))
    assert clf.net.member_outputs(torch.from_numpy(vec)).shape == (2, 8, 2)
    assert clf.calibration["val_nll_after"] <= clf.calibration["val_nll_before"] + 1e-9
    twin = fast_classifier(clf)
    np.testing.assert_allclose(twin.p_reliable(s, a, s, cluttered.scenes[0].obstacles, np.full(8, 1e-3)),
                               clf.p_reliable(s, a, s, cluttered.scenes[0].obstacles, np.full(8, 1e-3)), atol=1e-5)


def test_recovery_probability_of_planted_classifiers(cluttered):
    task = cluttered.task
    s = cluttered.states[0, :3]
    obs = cluttered.scenes[0].obstacles
    p = true_recovery_probability(ZeroMotion(), GripperSide(), task, s, obs, np.random.default_rng(0), n=8)
    np.testing.assert_array_equal(p, (s[:, 0] > 0).astype(float))  # zero motion: accepted iff x > 0 already


def test_recovery_trains_and_evaluates(tmp_path, collected):
    data = collected("dragging", "free", 8, 4, seed=6)  # grippers near x = 0: stuck on one side
    model, result, stats = train_recovery(ZeroMotion(), GripperSide(), data,
                                          load_config("recovery", overrides=TINY + ["n_samples=8", "extra_actions=0"]),
                                          tmp_path / "rec",
                                          progress=False)
    assert isinstance(model, RecoveryModel) and stats["train_examples"] >= 2
    _, _, more = train_recovery(ZeroMotion(), GripperSide(), data,
                                load_config("recovery", overrides=TINY + ["n_samples=8", "extra_actions=2"]),
                                progress=False)
    assert stats["examples"] < more["examples"] <= 3 * stats["examples"]  # simulated actions added
    figs = evaluate_recovery(model, ZeroMotion(), GripperSide(), data, max_states=3)
    for key in ("escape_rate_network", "escape_rate_random"):
        assert np.isnan(figs[key]) or 0.0 <= figs[key] <= 1.0
    assert figs["held_out_split"]


def test_scene_generation_fixture_has_obstacles():
    assert generate_scene(make_task("dragging"), "cluttered", 5).obstacles


def test_true_clearance_takes_the_nearer_of_start_and_true_next_and_bins_by_it():
    task = make_task("dragging")
    box = Obstacle("box", [0.0, 0.0, 0.1], [0.05, 0.05, 0.1])  # faces at x, y = +-0.05
    n, s = 3, task.state_dim

    def rope_at(x):  # gripper and every rope point at (x, 0, 0.05)
        return np.tile([x, 0.0, 0.05], s // 3)
    start = np.stack([rope_at(0.06), rope_at(0.3), rope_at(0.5)])
    true_next = np.stack([rope_at(0.5), rope_at(0.12), rope_at(0.5)])
    obstacles = [[box], [box], []]
    lt = LabeledTransitions(start, np.zeros((n, task.action_dim)), start, true_next, np.array([0.01, 0.1, 0.01]),
                            np.array([True, False, True]), np.array([1e-4, 1e-3, 1e-5]), np.arange(n), obstacles,
                            np.zeros(n, int))
    np.testing.assert_allclose(true_clearance(task, lt), [0.01, 0.07, 1.0], atol=1e-6)
    bins = clearance_figures(task, lt, np.array([0.9, 0.2, 0.8]), n_resamples=0)
    assert [bins[k]["n"] for k in ("contact", "near", "free")] == [1, 1, 1]
    assert bins["near"]["positive_fraction"] == 0.0 and bins["free"]["median_error_m"] == pytest.approx(0.01)
    # p already ranks the one unreliable transition lowest: perfect anywhere changes nothing
    assert all(b["overall_auroc_if_perfect_here"] == pytest.approx(1.0) for b in bins.values())
    worse = clearance_figures(task, lt, np.array([0.1, 0.5, 0.8]), n_resamples=0)  # contact ranked below near
    assert worse["contact"]["overall_auroc_if_perfect_here"] == pytest.approx(1.0)
    assert worse["free"]["overall_auroc_if_perfect_here"] == pytest.approx(0.5)
