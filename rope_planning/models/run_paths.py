"""Finding the runs a model run depends on: explicit option, recorded path, or sibling directory."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from rope_planning.errors import RopePlanningError
from rope_planning.models.checkpoint import checkpoint_path


def resolve_run(path: str | Path) -> Path:
    """A run directory or checkpoint file -> absolute run directory (or file when given a loose file)."""
    p = checkpoint_path(path).resolve()
    return p.parent if p.name == "model.safetensors" else p


def run_info(run: str | Path) -> dict[str, Any]:
    """The run's config.yaml (empty when the run is a bare checkpoint)."""
    p = Path(run)
    f = (p if p.is_dir() else p.parent) / "config.yaml"
    return yaml.safe_load(f.read_text()) if f.is_file() else {}


def dependency(run: str | Path, name: str, explicit: Path | None) -> Path:
    """The `name` run ("dynamics", "classifier") that `run` was trained with."""
    if explicit is not None:
        return explicit
    recorded = run_info(run).get(name)
    if recorded and Path(recorded).exists():
        return Path(recorded)
    base = Path(run) if Path(run).is_dir() else Path(run).parent
    sibling = base.parent / name
    if sibling.exists():
        return sibling
    raise RopePlanningError(f"cannot find the {name} run of {run}: pass --{name} RUN")
