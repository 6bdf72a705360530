"""scripts/trust_diagnostics.py: the stacked window-step check finds information the logit lacks."""

import importlib.util
from pathlib import Path

import numpy as np

from rope_planning.learning.reliability_labels import LabeledTransitions

_SPEC = importlib.util.spec_from_file_location("trust_diagnostics",
                                               Path(__file__).parents[1] / "scripts" / "trust_diagnostics.py")
diag = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(diag)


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
