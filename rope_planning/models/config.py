"""Typed configuration of the learned models, loadable from named YAML presets with overrides.

A preset is a YAML file in `rope_planning/configs/` (`dynamics`, `full_dynamics`, `classifier`,
`classifier_grid`, `recovery`, ...) or any path. Overrides are `key=value` strings, with dotted
keys for the training section: `hidden=[512,512]`, `train.horizon=10`, `variant=gaussian`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from rope_planning.previews import preview
from rope_planning.safe_yaml import load_yaml_file, load_yaml_text
from rope_planning.tasks import task_class, task_names
from rope_planning.typed_config import ConfigError, Wording, from_dict  # ConfigError: raised by both

DYNAMICS_VARIANTS = ("deterministic", "gaussian", "ensemble", "dropout", "pe")
CLASSIFIER_ENCODERS = ("sdf", "grid")


@dataclass
class TrainConfig:
    """Optimisation settings shared by all three networks."""

    horizon: int = 5  # rollout loss horizon (steps); dynamics only
    lr: float = 1e-3
    batch_size: int = 64
    max_epochs: int = 200
    patience: int = 10  # early stopping: epochs without validation improvement
    val_fraction: float = 0.15  # of trajectories held out for validation
    weight_decay: float = 0.0
    seed: int = 0
    max_minutes: float = 0.0  # wall-clock cap on training; 0 = none
    grad_clip: float = 10.0  # max gradient norm per step; 0 = no clipping

    def __post_init__(self) -> None:
        if self.horizon < 1 or self.batch_size < 1 or self.max_epochs < 1:
            raise ConfigError("train.horizon, train.batch_size and train.max_epochs must be >= 1")
        if not 0.0 < self.val_fraction < 1.0:
            raise ConfigError(f"train.val_fraction must be in (0, 1), got {self.val_fraction}")
        if not 0.0 < self.lr <= 1e6:  # torch's Adam overflows far above this
            raise ConfigError(f"train.lr must be in (0, 1e6], got {self.lr}")


@dataclass
class DynamicsConfig:
    """Residual MLP dynamics s' = s + f(s, a) in the task's local frame."""

    kind: str = "dynamics"
    variant: str = "ensemble"
    residual: bool = True
    hidden: list[int] = field(default_factory=lambda: [256, 256])
    ensemble_size: int = 4  # members (ensemble) or MC samples (dropout)
    dropout: float = 0.0
    env_features: bool = False  # "full dynamics": signed distance at rope points and grippers as input
    min_log_var: float = -14.0  # gaussian head clamp (normalised units)
    max_log_var: float = 2.0
    nll_steps: int = 0  # pe: rollout steps scored by the Gaussian NLL (0 = every step of train.horizon)
    mse_weight: float = 0.0  # pe: weight of the members' rollout MSE (every step) added to the NLL
    nll_detach_mean: bool = False  # pe: the NLL trains only the log-variance head (the means: the MSE)
    calibrate: bool = True  # pe: fit one variance scale per coordinate on the validation split
    train: TrainConfig = field(default_factory=TrainConfig)

    def __post_init__(self) -> None:
        if self.variant not in DYNAMICS_VARIANTS:
            raise ConfigError(f"unknown dynamics variant {preview(self.variant)} "
                              f"(one of {', '.join(DYNAMICS_VARIANTS)})")
        if self.variant == "dropout" and not 0.0 < self.dropout < 1.0:
            raise ConfigError("variant 'dropout' needs 0 < dropout < 1")
        if self.ensemble_size < 1:
            raise ConfigError("ensemble_size must be >= 1")
        if self.nll_steps < 0 or self.mse_weight < 0:
            raise ConfigError("nll_steps and mse_weight must be >= 0")

    @property
    def members(self) -> int:
        """Number of weight sets stored (1 unless an ensemble or a probabilistic ensemble `pe`)."""
        return self.ensemble_size if self.variant in ("ensemble", "pe") else 1


@dataclass
class ClassifierConfig:
    """Reliability classifier: p(dynamics prediction within `threshold` of the truth)."""

    kind: str = "classifier"
    encoder: str = "sdf"
    hidden: list[int] = field(default_factory=lambda: [128, 128])
    threshold: float | None = None  # m, on the flattened rope vector; None = task default
    start_threshold: float | None = None  # m; None = threshold
    use_disagreement: bool = False
    sdf_gradient: bool = False
    grid_shape: list[int] | None = None
    grid_resolution: float | None = None
    conv_channels: list[int] = field(default_factory=lambda: [8, 16])
    label_horizon: int = 3  # open-loop steps per labelling window (1 = one step from the true state)
    max_examples: int = 0  # cap on training examples after balancing; 0 = all
    downsample: bool = True  # balance by down-sampling the majority class (else class weights only)
    dropout: float = 0.0
    calibrate: bool = True  # Platt scaling on the validation trajectories, folded into the last layer
    contact_features: bool = False  # features.contact_features: distance change, segment minimum, near flags
    contact_margin: float = 0.03  # m: "near an obstacle" for the contact features
    members: int = 1  # independently initialised MLPs, each with its own loss; p from their mean logit
    error_weight: float = 0.0  # > 0: a second output regresses log10(error / threshold), this weight x MSE
    train: TrainConfig = field(default_factory=lambda: TrainConfig(val_fraction=0.2))

    def __post_init__(self) -> None:
        if self.label_horizon < 1:
            raise ConfigError("label_horizon must be >= 1")
        if self.members < 1:
            raise ConfigError("members must be >= 1")
        if self.encoder not in CLASSIFIER_ENCODERS:
            raise ConfigError(f"unknown classifier encoder {preview(self.encoder)} "
                              f"(one of {', '.join(CLASSIFIER_ENCODERS)})")


@dataclass
class RecoveryModelConfig:
    """Recovery network: predicted fraction of sampled actions accepted after taking this action."""

    kind: str = "recovery"
    hidden: list[int] = field(default_factory=lambda: [128, 128])
    n_samples: int = 32
    positive_weight: float | None = None  # None = n_negative / n_positive
    max_trajectories: int = 0  # label only the first N trajectories (about 12 ms per state); 0 = all
    stuck_threshold: float = 0.0  # states with recovery probability <= this are "stuck" (reference: 0)
    extra_actions: int = 0  # per stuck state, this many more simulated random actions as examples
    train: TrainConfig = field(default_factory=lambda: TrainConfig(val_fraction=0.2))


CONFIG_TYPES: dict[str, type] = {"dynamics": DynamicsConfig, "classifier": ClassifierConfig,
                                 "recovery": RecoveryModelConfig}

# Label thresholds (m, flattened rope vector): each task's `label_threshold` (the reference's; REFERENCE.md).
DEFAULT_THRESHOLDS = {n: task_class(n).label_threshold for n in task_names() if task_class(n).label_threshold}


def preset_names() -> list[str]:
    """The model presets (configs/*.yaml but the planner presets, configs/planner_*.yaml)."""
    return sorted(p.name[:-5] for p in resources.files("rope_planning.configs").iterdir()
                  if p.name.endswith(".yaml") and not p.name.startswith("planner_"))


def _read_preset(name_or_path: str | Path) -> dict[str, Any]:
    """A preset's or a YAML file's mapping (read through `safe_yaml`: no aliases, bounded size)."""
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml") or path.exists():
        if not path.exists():
            raise ConfigError(f"config file not found: {path}")
        data = load_yaml_file(path, f"config {path}") or {}
    else:
        res = resources.files("rope_planning.configs").joinpath(f"{name_or_path}.yaml")
        if not res.is_file():
            raise ConfigError(f"unknown config preset {preview(str(name_or_path))} "
                              f"(presets: {', '.join(preset_names())})")
        data = load_yaml_text(res.read_text(), f"config preset {name_or_path}") or {}
    if not isinstance(data, dict):
        raise ConfigError(f"config {name_or_path}: expected a mapping")
    return data


def apply_overrides(data: dict[str, Any], overrides: list[str],
                    aliases: dict[str, str] | None = None) -> dict[str, Any]:
    """`["a=1", "train.lr=3e-4"]` applied to a nested dict (values parsed as YAML); a key of `aliases`
    stands for its dotted key (the planner's flat names); messages quote the override as given."""
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in data.items()}
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"override {preview(item)} is not key=value")
        key, value = item.split("=", 1)
        parts = (aliases or {}).get(key.strip(), key.strip()).split(".")
        node = out
        for p in parts[:-1]:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise ConfigError(f"override {preview(item)}: {preview(p)} is not a section")
        node[parts[-1]] = _number_or_yaml(value, f"override {preview(item)}")
    return out


def _number_or_yaml(text: str, source: str = "override") -> Any:
    """A YAML value, except that numbers YAML 1.1 reads as strings (`3e-4`, `1e6`) become floats."""
    value = load_yaml_text(text, source, lines=False)
    if isinstance(value, str):
        try:
            return float(value) if value.strip().lower() not in ("nan", "inf", "-inf", "+inf") else value
        except ValueError:
            return value
    return value


def config_from_dict(data: dict[str, Any], kind: str | None = None) -> Any:
    """Build the typed config; unknown keys are refused with their names."""
    kind = kind or data.get("kind")
    if kind not in CONFIG_TYPES:
        raise ConfigError(f"config needs kind one of {', '.join(CONFIG_TYPES)}, got {preview(kind)}")
    if data.get("kind", kind) != kind:
        raise ConfigError(f"config is for a {preview(data['kind'])} model, expected {kind!r}")
    cls = CONFIG_TYPES[kind]
    try:
        return from_dict(cls, {**data, "kind": kind}, wording=Wording(top=kind))
    except TypeError as e:
        raise ConfigError(f"invalid {kind} config: {e}") from None


def load_config(kind: str, preset: str | Path | None = None, overrides: list[str] | None = None) -> Any:
    """Typed config of `kind` from a preset name or YAML path (default: the preset named `kind`)."""
    data = _read_preset(preset or kind)
    return config_from_dict(apply_overrides(data, overrides or []), kind)


def config_to_dict(config: Any) -> dict[str, Any]:
    return dataclasses.asdict(config)
