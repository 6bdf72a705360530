"""One loader for the planner: the trained models of a task, from one directory.

Layout: `<directory>/dynamics/`, `classifier/`, `recovery/`, `full_dynamics/`, each a run
directory (with `model.safetensors`) or a `<name>.safetensors` file directly in `<directory>`.
Shipped defaults live in `<repo>/data/models/<task>/`.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import rope_planning
from rope_planning.errors import RopePlanningError
from rope_planning.models.checkpoint import CHECKPOINT_NAME
from rope_planning.models.classifier import LearnedClassifier, load_classifier
from rope_planning.models.dynamics import LearnedDynamics, load_dynamics
from rope_planning.models.recovery import LearnedRecovery, load_recovery
from rope_planning.tasks import Task, make_task

log = logging.getLogger(__name__)

COMPONENTS = ("dynamics", "classifier", "recovery", "full_dynamics")


@dataclass
class ModelBundle:
    """The models of one task; any may be None when its checkpoint is absent."""

    task: Task
    dynamics: LearnedDynamics | None = None
    classifier: LearnedClassifier | None = None
    recovery: LearnedRecovery | None = None
    full_dynamics: LearnedDynamics | None = None


def default_models_dir(task_name: str) -> Path:
    """`<repo>/data/models/<task>`: where scripts/build_models.py writes the shipped models."""
    return Path(rope_planning.__file__).parent.parent / "data" / "models" / task_name


def _find(directory: Path, name: str) -> Path | None:
    for candidate in (directory / name / CHECKPOINT_NAME, directory / f"{name}.safetensors"):
        if candidate.is_file():
            return candidate
    return None


def load_model_bundle(directory: str | Path, task: Task | str) -> ModelBundle:
    """Load whatever of dynamics / classifier / recovery / full_dynamics `directory` holds, checked
    against `task`; the classifier gets the dynamics attached (for disagreement inputs)."""
    task = make_task(task) if isinstance(task, str) else task
    d = Path(directory)
    if not d.is_dir():
        raise RopePlanningError(f"models directory not found: {d}")
    paths = {name: _find(d, name) for name in COMPONENTS}
    if not any(paths.values()):
        raise RopePlanningError(f"{d} holds no model checkpoints (expected {', '.join(COMPONENTS)})")
    bundle = ModelBundle(task)
    if paths["dynamics"]:
        bundle.dynamics = load_dynamics(paths["dynamics"], task)
    if paths["full_dynamics"]:
        bundle.full_dynamics = load_dynamics(paths["full_dynamics"], task)
    if paths["classifier"]:
        bundle.classifier = load_classifier(paths["classifier"], task, bundle.dynamics)
        trained_with = bundle.classifier.meta.get("extra", {}).get("dynamics_dataset_id")
        if bundle.dynamics is not None and trained_with and trained_with != bundle.dynamics.dataset_id:
            log.warning("%s: classifier was labelled with a dynamics model trained on dataset %s, the bundle's "
                        "dynamics was trained on %s", d, trained_with, bundle.dynamics.dataset_id)
    if paths["recovery"]:
        bundle.recovery = load_recovery(paths["recovery"], task)
    return bundle
