"""The stacking of rope_planning/learning/stacked_auroc.py (used by scripts/experiments/trust_diagnostics.py
and hidden_state_check.py) and scripts/experiments/velocity_oracle.py: the measuring parts find what they should."""

import sys
from pathlib import Path

import numpy as np

from rope_planning.learning import stacked_auroc as diag
from rope_planning.learning.reliability_labels import LabeledTransitions

# The experiments import each other as plain modules from their folder (scripts/experiments/experiment_cli.py).
sys.path.insert(0, str(Path(__file__).parents[1] / "scripts" / "experiments"))
import velocity_oracle as oracle  # noqa: E402


def _windows(n_traj: int, rng: np.random.Generator) -> tuple[LabeledTransitions, np.ndarray]:
    step = np.tile([0, 1, 2], n_traj * 4)
    traj = np.repeat(np.arange(n_traj), 12)
    n = len(step)
    label = np.where(step == 0, rng.random(n) < 0.9, rng.random(n) < 0.2)  # chained steps mostly fail
    probs = np.clip(0.5 + 0.2 * (label - 0.5) + 0.3 * rng.standard_normal(n), 0.01, 0.99)  # blind to the step
    z = np.zeros((n, 3))
    lt = LabeledTransitions(z, z, z, z, np.zeros(n), label, np.full(n, 1e-4), traj, [[] for _ in range(n)], step)
    return lt, probs


def test_the_window_step_lifts_the_auroc_when_the_logit_ignores_it():
    lt, probs = _windows(60, np.random.default_rng(0))
    out = diag.stacked_window_step(lt, probs, resamples=200)
    base, stacked = out["logit"], out["logit + window step"]
    assert stacked["auroc"] > base["auroc"] + 0.1
    assert stacked["minus_first"]["ci"][0] > 0 and base["minus_first"]["difference"] == 0.0


def test_point_velocities_match_the_motion_of_the_observed_points():
    import mujoco

    from rope_planning.scenes import generate_scene
    from rope_planning.sim.rope_env import RopeEnv
    from rope_planning.tasks import make_task

    task = make_task("dual")
    env = RopeEnv(task, generate_scene(task, "free", seed=3))
    env.reset()
    env.step(np.array([0.05, 0.0, 0.03, 0.0, 0.05, -0.03]))  # the rope is moving when the action ends
    dt = env.model.opt.timestep
    before, v = env.rope.points(env.data).copy(), oracle.point_velocities(env)
    mujoco.mj_step(env.model, env.data)
    moved = (env.rope.points(env.data) - before) / dt
    assert v.shape == before.shape and np.abs(v).max() > 0.01
    np.testing.assert_allclose(v, moved, atol=0.1 * np.abs(v).max())


def test_the_oracle_mlp_learns_a_label_carried_by_an_extra_input():
    rng = np.random.default_rng(0)
    x = rng.standard_normal((3000, 4))
    y = x[:, 3] + 0.3 * rng.standard_normal(3000) > 0
    traj = np.repeat(np.arange(300), 10)
    net, mu, sd = oracle.train_mlp(x, y, traj, epochs=15)
    from rope_planning.learning.metrics import auroc
    assert auroc(y, oracle.scores(net, mu, sd, x)) > 0.9
    net, mu, sd = oracle.train_mlp(x[:, :3], y, traj, epochs=15)  # without the input that carries it
    assert auroc(y, oracle.scores(net, mu, sd, x[:, :3])) < 0.7
