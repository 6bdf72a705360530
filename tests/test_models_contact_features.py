"""Contact features of a transition and the numpy twin of a classifier that uses them."""

import numpy as np
import pytest
import torch

from rope_planning.geometry import Obstacle
from rope_planning.models.classifier import LearnedClassifier
from rope_planning.models.config import ClassifierConfig
from rope_planning.models.fast_classifier import fast_classifier
from rope_planning.models.features import (SEGMENT_FRACTIONS, contact_feature_dim, contact_features, sdf_features,
                                           transition_sdf)
from rope_planning.scenes import generate_scene
from rope_planning.tasks import make_task


def test_contact_features_of_a_rope_crossing_a_box():
    task = make_task("dragging")
    p = task.n_grippers + task.n_points
    box = [Obstacle("box", [0.0, 0.0, 0.0], [0.05, 0.05, 0.05])]  # half sizes: faces at +-0.05
    cur = np.zeros((1, p, 3))
    cur[0, :, 0] = 0.15  # every point 0.10 m outside the +x face
    nxt = cur.copy()
    nxt[0, :, 0] = -0.15  # ... and through the box to 0.10 m beyond the -x face
    nxt[0, 0, 0] = 0.12  # the gripper only moves 3 cm closer
    f = contact_features(task, cur.reshape(1, -1), nxt.reshape(1, -1), box, margin=0.03)
    assert f.shape == (1, contact_feature_dim(task))
    delta, seg, near0, near1 = (f[0, i * p:(i + 1) * p] for i in range(4))
    np.testing.assert_allclose(delta[1:], 0.0, atol=1e-6)
    assert delta[0] == pytest.approx(-0.03, abs=1e-6)
    np.testing.assert_allclose(seg[1:], -0.05, atol=1e-6)  # the segment midpoint is the box centre
    assert seg[0] == pytest.approx(0.07, abs=1e-6) and not near0.any() and not near1.any()
    d0, d1, dseg, n0, n1, pen = f[0, 4 * p:]
    assert (d0, d1, dseg, n0, n1, pen) == pytest.approx((0.1, 0.1, -0.05, 0, 0, 0), abs=1e-6)
    inside = cur.copy()
    inside[0, 1:, 0] = 0.04  # rope inside the box by 1 cm: penetration radius + 0.01 per point
    f2 = contact_features(task, cur.reshape(1, -1), inside.reshape(1, -1), box, margin=0.03)
    assert f2[0, -2] == task.n_points and f2[0, -1] == pytest.approx(task.n_points * (task.rope.radius + 0.01))
    free = contact_features(task, cur.reshape(1, -1), nxt.reshape(1, -1), [], margin=0.03)
    assert free[0, p:2 * p].min() > 0.1  # no obstacles: capped distances


@pytest.mark.parametrize("task_name,use_disagreement,members", [("dragging", True, 1), ("dual", False, 3)])
def test_numpy_twin_matches_torch_with_contact_features(task_name, use_disagreement, members):
    task = make_task(task_name)
    scene = generate_scene(task, "cluttered", seed=4)
    clf = LearnedClassifier(task, ClassifierConfig(hidden=[16, 8], contact_features=True, members=members,
                                                   use_disagreement=use_disagreement), threshold=0.05)
    gen = torch.Generator().manual_seed(0)
    with torch.no_grad():
        for name, t in clf.net.named_parameters():
            t.copy_(torch.randn(t.shape, generator=gen) / (t.shape[-2] if "weights" in name else 4) ** 0.5)
        clf.net.norm.std.copy_(torch.rand(clf.net.norm.std.shape, generator=gen) + 0.05)
    rng = np.random.default_rng(1)
    s = scene.start[None] + rng.normal(0, 0.05, (48, task.state_dim))
    pred = s + rng.normal(0, 0.03, s.shape)
    a = task.clip_action(np.stack([task.sample_action(rng) for _ in range(48)]))
    dis = rng.uniform(1e-5, 1e-2, 48) if use_disagreement else None
    ref = clf.p_reliable(s, a, pred, scene.obstacles, dis)
    assert 0.01 < ref.std()  # the features reach the output
    vec, _ = clf.features(s, a, pred, scene.obstacles, dis)
    each = clf.net.member_logits(torch.from_numpy(vec)).detach().numpy()
    assert each.shape == (members, 48) and (members == 1 or each.std(0).mean() > 0.01)  # members differ
    fast = fast_classifier(clf)
    assert fast is not clf
    np.testing.assert_allclose(fast.p_reliable(s, a, pred, scene.obstacles, dis), ref, atol=1e-5)
    np.testing.assert_allclose(fast.p_reliable(s[:1], a[:1], pred[:1], scene.obstacles,
                                               None if dis is None else dis[:1]), ref[:1], atol=1e-5)


def test_transition_sdf_rows_are_the_plain_distances():
    task = make_task("dual")
    scene = generate_scene(task, "cluttered", seed=5)
    rng = np.random.default_rng(2)
    s = (scene.start[None] + rng.normal(0, 0.05, (16, task.state_dim))).astype(np.float32)
    pred = (s + rng.normal(0, 0.03, s.shape)).astype(np.float32)
    d = transition_sdf(task, s, pred, scene.obstacles)
    assert d.shape == (16, 2 + len(SEGMENT_FRACTIONS), task.n_grippers + task.n_points)
    np.testing.assert_array_equal(d[:, 0], sdf_features(task, s, scene.obstacles, gradient=False))
    np.testing.assert_array_equal(d[:, 1], sdf_features(task, pred, scene.obstacles, gradient=False))
