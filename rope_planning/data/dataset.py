"""Reading and validating collected datasets."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rope_planning.data.dataset_checks import chunk_problems
from rope_planning.data.dataset_format import (MANIFEST, DatasetError, dataset_id, read_chunk, read_manifest,
                                               sha256_file)
from rope_planning.errors import RopePlanningError
from rope_planning.scenes import Scene
from rope_planning.tasks import Task, task_from_config


@dataclass
class ValidationReport:
    ok: bool
    errors: list[str] = field(default_factory=list)
    trajectories: int = 0
    transitions: int = 0


def validate_dataset(directory: str | Path, require_complete: bool = True) -> ValidationReport:
    """Check the manifest, and every chunk's checksum, dtypes, shapes, finiteness, magnitudes, indices and
    physics (`dataset_checks`, `physics_checks`); never raises on bad chunks (an unusable manifest raises
    DatasetError)."""
    directory = Path(directory)
    manifest = read_manifest(directory)
    task = manifest_task(directory, manifest)
    steps = manifest["generator"]["steps"]
    errors: list[str] = []
    n = 0
    seen: set[int] = set()
    files = [e["file"] for e in manifest["chunks"]]
    if len(set(files)) != len(files):
        errors.append(f"{directory / MANIFEST}: chunks lists a file twice")
    for entry in manifest["chunks"]:
        path = directory / entry["file"]
        if not path.exists():
            errors.append(f"{path}: missing chunk file")
            continue
        if sha256_file(path) != entry["sha256"]:
            errors.append(f"{path}: checksum mismatch (truncated or modified)")
            continue
        try:
            arrays = read_chunk(path)
        except DatasetError as e:
            errors.append(str(e))
            continue
        problems = chunk_problems(path, arrays, entry, task, manifest["generator"])
        if problems:
            errors.extend(problems)
            continue
        c = entry["count"]
        dup = seen.intersection(arrays["index"].tolist())
        if dup:
            errors.append(f"{path}: trajectory indices {sorted(dup)[:5]} appear twice")
        seen.update(arrays["index"].tolist())
        n += c
    total = manifest["generator"]["trajectories"]
    if require_complete and n != total and not errors:
        errors.append(f"{directory}: {n} of {total} trajectories present (incomplete; rerun collect to resume)")
    if manifest["counts"]["trajectories"] != n and not errors:
        counted = manifest["counts"]["trajectories"]
        errors.append(f"{directory / MANIFEST}: counts.trajectories is {counted}, the chunks hold {n}")
    if manifest["counts"]["transitions"] != n * steps and not errors:
        errors.append(f"{directory / MANIFEST}: counts.transitions is {manifest['counts']['transitions']}, the "
                      f"chunks hold {n * steps} ({n} trajectories x {steps} steps)")
    return ValidationReport(not errors, errors, n, n * steps)


def manifest_task(directory: Path, manifest: dict[str, Any]) -> Task:
    """The task the manifest's `task_config` rebuilds; DatasetError naming the field if it cannot."""
    try:
        return task_from_config(manifest["task_config"])
    except (RopePlanningError, ValueError, TypeError, KeyError, AttributeError) as e:
        msg = e.args[0] if isinstance(e, KeyError) and e.args else e
        raise DatasetError(f"{Path(directory) / MANIFEST}: field 'task_config' does not describe a task "
                           f"({type(e).__name__}: {msg})") from None


@dataclass
class Dataset:
    """A loaded dataset, what the models train and are evaluated on. Arrays are ordered by trajectory
    index; `scenes[m]` is the scene of trajectory m."""

    directory: Path
    manifest: dict[str, Any]
    task: Task
    states: np.ndarray  # [M, T+1, S] float32 (m)
    actions: np.ndarray  # [M, T, A] float32 (m)
    scene_json: list[str]  # one scene JSON per trajectory
    attempts: np.ndarray  # [M]

    def __post_init__(self) -> None:
        m, t1, s = self.states.shape
        if s != self.task.state_dim:
            raise RopePlanningError(f"dataset states have {s} numbers, task {self.task.name!r} needs "
                                    f"{self.task.state_dim}")
        if self.actions.shape != (m, t1 - 1, self.task.action_dim):
            raise RopePlanningError(f"dataset actions have shape {self.actions.shape}, expected "
                                    f"{(m, t1 - 1, self.task.action_dim)}")
        if len(self.scene_json) != m or len(self.attempts) != m:
            raise RopePlanningError(f"dataset has {len(self.scene_json)} scenes and {len(self.attempts)} attempt "
                                    f"counts for {m} trajectories")

    @property
    def dataset_id(self) -> str:
        return dataset_id(self.manifest)

    @property
    def scenes(self) -> list[Scene]:
        if not hasattr(self, "_scenes"):
            self._scenes = [Scene.from_dict(json.loads(s), validate=False) for s in self.scene_json]
        return self._scenes

    @property
    def steps(self) -> int:
        """Actions per trajectory (T)."""
        return self.actions.shape[1]

    @property
    def constrained(self) -> bool:
        """True when any trajectory has obstacles."""
        return any(s.obstacles for s in self.scenes)

    def subset(self, index: np.ndarray) -> Dataset:
        """The trajectories `index` [K] (in that order); keeps the manifest, so the `dataset_id`, of the whole."""
        index = np.asarray(index, dtype=int)
        part = Dataset(self.directory, self.manifest, self.task, self.states[index], self.actions[index],
                       [self.scene_json[i] for i in index], self.attempts[index])
        if hasattr(self, "_scenes"):
            part._scenes = [self._scenes[i] for i in index]
        return part

    def __len__(self) -> int:
        return len(self.states)

    def __repr__(self) -> str:
        return (f"Dataset({self.directory}, task={self.task.name}, trajectories={len(self)}, "
                f"steps={self.actions.shape[1]}, scenes={self.manifest['generator']['scenes']})")


def load_dataset(directory: str | Path, validate: bool = True) -> Dataset:
    """Load a dataset directory; with `validate`, refuse it unless complete and intact."""
    directory = Path(directory)
    if validate:
        report = validate_dataset(directory)
        if not report.ok:
            raise DatasetError(report.errors[0])
    manifest = read_manifest(directory)
    task = manifest_task(directory, manifest)
    parts = [read_chunk(directory / e["file"]) for e in sorted(manifest["chunks"], key=lambda c: c["first"])]
    if not parts:
        raise DatasetError(f"{directory}: dataset holds no trajectories")
    cat = {k: np.concatenate([p[k] for p in parts]) for k in ("states", "actions", "index", "attempts", "scenes")}
    order = np.argsort(cat["index"])
    return Dataset(directory, manifest, task, cat["states"][order], cat["actions"][order],
                   [str(s) for s in cat["scenes"][order]], cat["attempts"][order])
