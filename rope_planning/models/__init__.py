"""Learned models: residual dynamics with uncertainty, reliability classifier, recovery network.

Public API: `load_model_bundle(directory, task)` / `default_models_dir(task_name)` for the planner,
the three `load_*` functions, and the model classes implementing the Protocols in `interfaces`.
"""

from rope_planning.models.bundle import ModelBundle, default_models_dir, load_model_bundle
from rope_planning.models.checkpoint import CheckpointError
from rope_planning.models.classifier import LearnedClassifier, load_classifier
from rope_planning.models.config import ConfigError, load_config
from rope_planning.models.dynamics import LearnedDynamics, load_dynamics
from rope_planning.models.recovery import LearnedRecovery, load_recovery

__all__ = ["CheckpointError", "ConfigError", "LearnedClassifier", "LearnedDynamics", "LearnedRecovery",
           "ModelBundle", "default_models_dir", "load_classifier", "load_config", "load_dynamics",
           "load_model_bundle", "load_recovery"]
