"""Fixed test-scene suites: a folder of seeded scene files plus a manifest with their checksums.

Layout of a suite folder::

    suite.json        {"format", "name", "task", "kind", "package_version", "scenes": [{"id",
                       "file", "seed", "sha256"}, ...]}
    scene_000.json    one `Scene` per file (obstacles, start, goal)
    ...

Scene `i` of a task's suite is `generate_scene(task, "blocked", SUITE_FIRST_SEED + i)`: a cluttered
scene whose goal lies at least 0.35 m from the rope's goal point, behind one more obstacle placed on
the straight way there, so that a plan must bring the rope near obstacles. The seeds
start far above those the data collector uses (which count up from the user's --seed, usually
small), so test scenes are not training scenes. A folder of scene files without ``suite.json``
also works as a suite (its scenes in file-name order).

Loading validates every scene (`Scene.load`: field types and ranges, start and goal clear of
obstacles). A scene that fails is left out of `scene_ids`/`scene_files` and listed in
`Suite.skipped` as (file name, reason), so one bad file does not stop a benchmark of the others; a
run records the skipped scenes in run.json. A suite with no usable scene, or a scene file whose
checksum differs from suite.json, is refused as a whole.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rope_planning.atomic_files import atomic_write_text
from rope_planning.errors import RopePlanningError
from rope_planning.scenes import Scene, generate_scene
from rope_planning.tasks import make_task
from rope_planning.version import __version__

SUITE_FORMAT = 1
SUITE_MANIFEST = "suite.json"
SUITE_FIRST_SEED = 1_000_000
FULL_SUITE_SIZE = 100
QUICK_SUITE_SIZE = 5


class SuiteError(RopePlanningError):
    """A suite folder that cannot be used (missing, empty, checksum mismatch, mixed tasks)."""


@dataclass(frozen=True)
class Suite:
    """A loaded suite: scene ids in order, with the file each one lives in."""

    path: Path
    name: str
    task: str
    scene_ids: tuple[str, ...]
    scene_files: tuple[Path, ...]
    suite_id: str  # sha256 over the scene files' checksums, 16 hex digits
    skipped: tuple[tuple[str, str], ...] = ()  # (file name, why) of scenes that failed validation

    def __len__(self) -> int:
        return len(self.scene_ids)


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _suite_id(checksums: list[str]) -> str:
    return hashlib.sha256("".join(checksums).encode()).hexdigest()[:16]


def _usable_scenes(root: Path, ids: list[str], files: list[Path], task: str | None
                   ) -> tuple[list[str], list[Path], list[tuple[str, str]], set[str]]:
    """Split scenes into those that load and validate and those skipped (file name, reason).
    With `task`, a scene of another task is skipped too. Also returns the tasks of the usable ones."""
    good_ids, good_files, skipped, tasks = [], [], [], set()
    for scene_id, path in zip(ids, files):
        try:
            scene = Scene.load(path)
        except RopePlanningError as e:
            skipped.append((path.name, str(e).removeprefix(f"{path}: ")))
            continue
        if task is not None and scene.task != task:
            skipped.append((path.name, f"a {scene.task!r} scene in a {task!r} suite"))
            continue
        good_ids.append(scene_id)
        good_files.append(path)
        tasks.add(scene.task)
    if not good_ids:
        why = "; ".join(f"{name}: {reason}" for name, reason in skipped[:3])
        raise SuiteError(f"{root}: no usable scene ({len(skipped)} failed validation: {why})")
    return good_ids, good_files, skipped, tasks


def make_suite(
    task_name: str,
    out_dir: str | Path,
    n_scenes: int = FULL_SUITE_SIZE,
    first_seed: int = SUITE_FIRST_SEED,
    kind: str = "blocked",
    name: str | None = None,
) -> Suite:
    """Generate `n_scenes` scenes (seeds first_seed, first_seed+1, ...) into `out_dir` and load it.

    Existing scene files in `out_dir` are overwritten; the same arguments always give the same files.
    """
    if n_scenes < 1:
        raise SuiteError(f"a suite needs at least one scene, got {n_scenes}")
    task = make_task(task_name)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    entries = []
    for i in range(n_scenes):
        seed = first_seed + i
        scene_id = f"scene_{i:03d}"
        path = out / f"{scene_id}.json"
        generate_scene(task, kind, seed).save(path)
        entries.append({"id": scene_id, "file": path.name, "seed": seed, "sha256": _sha256(path)})
    manifest = {
        "format": SUITE_FORMAT,
        "name": name or out.name,
        "task": task_name,
        "kind": kind,
        "first_seed": first_seed,
        "n_scenes": n_scenes,
        "package_version": __version__,
        "generator": "rope_planning.scenes.generate_scene(task, kind, seed)",
        "task_config": task.config(),
        "scenes": entries,
    }
    atomic_write_text(out / SUITE_MANIFEST, json.dumps(manifest, indent=1) + "\n")
    return load_suite(out)


def load_suite(suite_dir: str | Path, verify: bool = True) -> Suite:
    """Read a suite folder; with `verify`, every scene file must match its recorded checksum."""
    root = Path(suite_dir)
    if not root.is_dir():
        raise SuiteError(f"suite folder not found: {root}")
    manifest_path = root / SUITE_MANIFEST
    if manifest_path.exists():
        return _load_with_manifest(root, manifest_path, verify)
    files = sorted(p for p in root.glob("*.json"))
    if not files:
        raise SuiteError(f"{root}: no {SUITE_MANIFEST} and no scene files (*.json)")
    ids, good, skipped, tasks = _usable_scenes(root, [p.stem for p in files], files, None)
    if len(tasks) != 1:
        raise SuiteError(f"{root}: scenes of several tasks ({', '.join(sorted(tasks))}) in one suite")
    return Suite(
        path=root,
        name=root.name,
        task=tasks.pop(),
        scene_ids=tuple(ids),
        scene_files=tuple(good),
        suite_id=_suite_id([_sha256(p) for p in files]),
        skipped=tuple(skipped),
    )


def _load_with_manifest(root: Path, manifest_path: Path, verify: bool) -> Suite:
    try:
        manifest: dict[str, Any] = json.loads(manifest_path.read_text())
        entries = manifest["scenes"]
        task = manifest["task"]
        ids = [e["id"] for e in entries]
        files = [root / e["file"] for e in entries]
        checksums = [e["sha256"] for e in entries]
    except (json.JSONDecodeError, KeyError, TypeError) as e:
        raise SuiteError(f"{manifest_path}: not a suite manifest ({e})") from None
    if not entries:
        raise SuiteError(f"{manifest_path}: the suite has no scenes")
    if len(set(ids)) != len(ids):
        raise SuiteError(f"{manifest_path}: duplicate scene ids")
    if verify:
        for path, checksum in zip(files, checksums):
            if not path.exists():
                raise SuiteError(f"{path}: listed in {SUITE_MANIFEST} but missing")
            if _sha256(path) != checksum:
                raise SuiteError(f"{path}: checksum does not match {SUITE_MANIFEST} (file changed?)")
    good_ids, good_files, skipped, _ = _usable_scenes(root, ids, files, task)
    return Suite(
        path=root,
        name=manifest.get("name", root.name),
        task=task,
        scene_ids=tuple(good_ids),
        scene_files=tuple(good_files),
        suite_id=_suite_id(checksums),
        skipped=tuple(skipped),
    )
