"""Run directories as the unit of reuse: a model run names the runs it was trained against (their path
and checksum, in its config.yaml), and training refuses to mix up two runs in one directory."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from rope_planning.errors import OutputFolderError, RopePlanningError
from rope_planning.models.checkpoint_files import checkpoint_path
from rope_planning.run_folders import TRAINING_RUN, claim_output_folder
from rope_planning.safe_yaml import YamlError, load_yaml_file


def resolve_run(path: str | Path) -> Path:
    """A run directory or checkpoint file -> absolute run directory (or file when given a loose file)."""
    p = checkpoint_path(path).resolve()
    return p.parent if p.name == "model.safetensors" else p


def run_info(run: str | Path) -> dict[str, Any]:
    """The run's config.yaml (empty when the run is a bare checkpoint)."""
    p = Path(run)
    f = (p if p.is_dir() else p.parent) / "config.yaml"
    return load_yaml_file(f) if f.is_file() else {}


class DependencyRunError(RopePlanningError):
    """The `name` run ("dynamics", "classifier") a run was trained against cannot be found as recorded;
    giving that run explicitly resolves it."""

    def __init__(self, message: str, name: str):
        super().__init__(message)
        self.name = name


def dependency(run: str | Path, name: str, explicit: Path | None) -> Path:
    """The `name` run ("dynamics", "classifier") that `run` was trained against: `explicit` when
    given, else the run its config.yaml names (`name`: a path relative to `run`'s folder, or an
    absolute one as older runs record), which must hold the checkpoint whose SHA-256 it records
    (`{name}_sha256`). When the named run is missing, the sibling runs of `run` (the other folders of its
    parent, as in a shipped bundle data/models/<task>/{dynamics,classifier,recovery}) are searched for that
    checksum: a sibling is taken only if its checkpoint has that SHA-256, never by its name.
    RopePlanningError, one line, when no run holds it or the named run holds another checkpoint."""
    if explicit is not None:
        return explicit
    info = run_info(run)
    recorded, want = info.get(name), info.get(f"{name}_sha256")
    if not recorded or not want:
        raise DependencyRunError(f"{run} does not name the {name} run it was trained against (its config.yaml "
                                 f"has no {name!r} and {name}_sha256)", name)
    named = recorded_path(run, recorded)
    try:
        found = recorded_checksum(named)
    except RopePlanningError:
        sibling = sibling_with_checksum(run, want)
        if sibling is not None:
            return sibling
        raise DependencyRunError(f"the {name} run {named} that {run} was trained against is missing, and no run "
                                 f"beside it holds that checkpoint (sha256 {str(want)[:12]})", name) from None
    if found != want:
        raise DependencyRunError(f"the {name} run {named} holds another model (sha256 {str(found)[:12]}, {run} was "
                                 f"trained against {str(want)[:12]})", name)
    return named


def run_folder(run: str | Path) -> Path:
    """The folder of a run directory or of a loose checkpoint file."""
    p = Path(run)
    return p.parent if p.suffix == ".safetensors" else p


def recorded_path(run: str | Path, recorded: str | Path) -> Path:
    """A path recorded in `run`'s config.yaml: relative ones are relative to the run's folder."""
    p = Path(recorded)
    return p if p.is_absolute() else run_folder(run) / p


def sibling_with_checksum(run: str | Path, sha256: str) -> Path | None:
    """The first (by name) other run folder beside `run` whose checkpoint records `sha256`, else None."""
    here = run_folder(run).resolve()
    for other in sorted(here.parent.iterdir()) if here.parent.is_dir() else []:
        if other.resolve() == here or not (other / "model.safetensors").is_file():
            continue
        try:
            if recorded_checksum(other) == sha256:
                return other
        except RopePlanningError:  # an unreadable checkpoint beside the run is not the one
            continue
    return None


def provenance(out: str | Path, **paths: str | Path) -> dict[str, str]:
    """Paths to record in a run's config.yaml and checkpoint (`data=...`, `dynamics=...`), each relative to the
    run folder `out`, so that a build folder or a shipped bundle copied elsewhere still resolves them and no
    absolute path of the building machine is recorded."""
    base = Path(out).resolve()
    return {k: os.path.relpath(Path(v).resolve(), base) for k, v in paths.items()}


def recorded_checksum(run: str | Path) -> str | None:
    """The SHA-256 a run's checkpoint header records (its identity), without loading the weights."""
    from rope_planning.models.checkpoint import read_metadata  # lazy: torch

    return read_metadata(run).get("sha256")


RUN_FILES = ("config.yaml", "metrics.jsonl", "model.safetensors")


def run_identity(kind: str, task_name: str, dataset_id: str, config: dict[str, Any],
                 **dependencies: str | None) -> dict[str, Any]:
    """What makes two training runs the same run: model kind, task, data checksum (dataset id),
    resolved config and the checksums of the models it is trained against (`dynamics_sha256=...`)."""
    return {"kind": kind, "task": task_name, "dataset_id": dataset_id, "config": config,
            **{f"{name}_sha256": sha for name, sha in dependencies.items()}}


def _first_difference(a: Any, b: Any, key: str) -> str | None:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b), key=str):
            diff = _first_difference(a.get(k), b.get(k), f"{key}.{k}")
            if diff:
                return diff
        return None
    return None if a == b else f"{key} is {b!r:.60} there, {a!r:.60} now"


def claim_run_dir(out: str | Path, identity: dict[str, Any], overwrite: bool = False) -> str:
    """Decide what a training run may do with its folder OUT, before any training:

    - "new": OUT is absent or empty;
    - "overwrite": `overwrite` was given; the old run's files are removed now;
    - "finished": OUT holds this same run (see `run_identity`) with its checkpoint: nothing to do;
    - "restart": OUT holds this same run without a checkpoint (killed while training): train again.

    Anything else non-empty (another run, or a folder that is no run) is refused with one line
    (`OutputFolderError`); so are the folders `run_folders.claim_output_folder` never gives out
    (the filesystem root, the home folder, the checkout, a dataset or benchmark run), even with `overwrite`.
    """
    run = Path(out)
    if claim_output_folder(run, TRAINING_RUN, overwrite) == "new":
        return "new"
    if overwrite:
        for name in RUN_FILES:
            (run / name).unlink(missing_ok=True)
        return "overwrite"
    config_file = run / "config.yaml"
    try:
        info = load_yaml_file(config_file) or {}
    except YamlError:
        info = None
    if not isinstance(info, dict):
        raise OutputFolderError(f"{config_file}: unreadable run config", config_file, "another_or_overwrite")
    recorded = {"kind": (info.get("config") or {}).get("kind") if isinstance(info.get("config"), dict) else None,
                **{k: info.get(k) for k in identity if k != "kind"}}
    diff = _first_difference(identity, recorded, "")
    if diff:
        raise OutputFolderError(f"{run} holds another training run ({diff.lstrip('.')})", run,
                                "another_or_overwrite")
    checkpoint = run / "model.safetensors"
    if checkpoint.is_file():
        from rope_planning.models.checkpoint import read_metadata

        meta = read_metadata(checkpoint)
        if meta.get("config") == identity["config"] and meta.get("dataset_id") == identity["dataset_id"]:
            return "finished"
        checkpoint.unlink()
    return "restart"
