"""The run header `run.json`: what a benchmark run folder's trials were run with, checked on resume.

Fixed for the life of a folder (a resume that differs in any of them is refused, naming the field,
because its trials could not be compared with the ones already there): format, task, suite id,
budget, budget clock (robot, wall, extensions: planning/trial_clock.py), seed, trial function,
`trial_config` (for the planner: the full resolved `PlannerConfig` and the SHA-256 of every model
checkpoint) and package version. New fields (say, of a later record format) go in `FIXED_SETTINGS`
with a `RUN_FORMAT` bump, so older folders are refused by name rather than mixed. A change of form only is
read, not refused: a format-3 header (the planner config flat) is taken as the format-4 one it stands for
(`_upgraded`), so a run folder written before format 4 resumes, and is compared setting by setting.
Methods and scenes may be added on resume: every (scene, method) trial is still run with the same settings.
What code ran each session (git revision, library versions: `rope_planning.version.provenance`) is recorded
in its `sessions` entry and on every trial line, and never compared: a resume from another commit or
library build goes on.
"""

from __future__ import annotations

import json
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from rope_planning.atomic_files import atomic_write_text
from rope_planning.errors import OutputFolderError
from rope_planning.version import __version__

# 2: trial_config and package_version are fixed settings; 3: budget_clock; 4: the planner config nested
RUN_FORMAT = 4
RUN_MANIFEST = "run.json"
FIXED_SETTINGS = ("format", "task", "suite_id", "budget_s", "budget_clock", "seed", "trial_function",
                  "trial_config", "package_version")


def now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def write_header(out: Path, header: dict[str, Any]) -> None:
    atomic_write_text(out / RUN_MANIFEST, json.dumps(header, indent=1) + "\n")


def _first_difference(old: Any, new: Any, key: str) -> str | None:
    """'key.sub is X there, Y now' for the first differing leaf of two JSON values, else None."""
    if isinstance(old, dict) and isinstance(new, dict):
        for k in sorted(set(old) | set(new), key=str):
            if k not in old or k not in new:
                return f"{key}.{k} is {'absent' if k not in old else repr(old[k])[:60]} there, " \
                       f"{'absent' if k not in new else repr(new[k])[:60]} now"
            diff = _first_difference(old[k], new[k], f"{key}.{k}")
            if diff:
                return diff
        return None
    return None if old == new else f"{key} is {old!r:.60} there, {new!r:.60} now"


def _upgraded(header: dict[str, Any]) -> dict[str, Any]:
    """A format-3 header as format 4: its flat `trial_config.planner_config` in the nested form (keys
    renamed only, so a setting that differs still shows by name); any other header unchanged."""
    from rope_planning.planning.config import nest_flat  # the planner's own table of flat names

    trial_config = header.get("trial_config")
    if header.get("format") != 3 or not isinstance(trial_config, dict):
        return header
    if isinstance(trial_config.get("planner_config"), dict):
        trial_config = {**trial_config, "planner_config": nest_flat(trial_config["planner_config"])}
    return {**header, "format": 4, "trial_config": trial_config}


def _has_results(out: Path, files: tuple[str, ...]) -> bool:
    return any((out / f).is_file() and (out / f).stat().st_size > 0 for f in files)


def merge_header(out: Path, asked: dict[str, Any], result_files: tuple[str, ...]) -> dict[str, Any]:
    """The header to run under: a new one, or the folder's own when `asked` matches its fixed settings
    (methods are appended, the scene count grows). Refuses, in one line, a folder with results but no
    header, an unreadable header, or one whose fixed settings differ."""
    path = out / RUN_MANIFEST
    asked = {"format": RUN_FORMAT, **asked, "package_version": __version__}
    if not path.exists():
        if _has_results(out, result_files):
            raise OutputFolderError(f"{out} holds trials but no run header ({RUN_MANIFEST}), so what they were "
                                    "run with is unknown", out, "new")
        return {**asked, "created": now(), "sessions": []}
    try:
        old = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise OutputFolderError(f"{path}: unreadable run header ({e})", path, "new") from None
    if not isinstance(old, dict) or not isinstance(old.get("methods"), list) or \
            not isinstance(old.get("sessions"), list) or not isinstance(old.get("n_scenes"), int):
        raise OutputFolderError(f"{path}: not a benchmark run header (methods, n_scenes, sessions)", path, "new")
    old = _upgraded(old)
    for key in FIXED_SETTINGS:
        if key not in old:
            raise OutputFolderError(f"{out} holds a run whose header has no {key} (written by an older version): "
                                    "its trials cannot be checked against this run", out, "new")
        diff = _first_difference(old[key], asked[key], key)
        if diff:
            raise OutputFolderError(f"{out} holds a run with other settings ({diff})", out, "same_or_new")
    old["methods"] = old["methods"] + [m for m in asked["methods"] if m not in old["methods"]]
    old["n_scenes"] = max(old["n_scenes"], asked["n_scenes"])
    return old
