"""Reading a user's scene file at the command-line boundary: size-capped, and every way the file can
be wrong (a folder, too large, nested too deeply for the JSON parser) is a `RopePlanningError`.

`scene_file` and `models_path` are argparse types that also take a shipped name (`demo_dragging`,
`dragging_quick/scene_000`; models `dragging`, `dragging/classifier`; see `rope_planning.shipped_files`):
a path that exists wins, an unknown name is one line listing the shipped names."""

from __future__ import annotations

import argparse
from pathlib import Path

from rope_planning.cli.arg_types import MAX_SCENE_BYTES, InputPath, input_file
from rope_planning.errors import RopePlanningError
from rope_planning.scenes import Scene
from rope_planning.shipped_files import resolve_models, resolve_scene


def scene_file(text: str) -> InputPath:
    """argparse type: a scene file (`input_file(MAX_SCENE_BYTES)`), or the shipped scene of that name."""
    try:
        path = resolve_scene(text)
    except RopePlanningError as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    return input_file(MAX_SCENE_BYTES)(str(path))


def run_path(text: str) -> InputPath:
    """argparse type: a model run or checkpoint read by `evaluate`: the path, or the shipped run of that name
    (`dragging/classifier`); neither is left to the command to report (as `input_path`)."""
    if not text:
        raise argparse.ArgumentTypeError("empty path")
    try:
        return InputPath(resolve_models(text))
    except RopePlanningError:
        return InputPath(text)


def models_path(text: str) -> InputPath:
    """argparse type: a models folder, run folder or checkpoint, or the shipped models of that name."""
    if not text:
        raise argparse.ArgumentTypeError("empty path")
    try:
        return InputPath(resolve_models(text))
    except RopePlanningError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def load_scene(path: Path, max_bytes: int = MAX_SCENE_BYTES) -> Scene:
    """`Scene.load(path)` (validated), refusing a folder, a file over `max_bytes` and JSON nested
    too deeply to parse (RecursionError) with one line naming the file."""
    path = Path(path)
    if path.is_dir():
        raise RopePlanningError(f"{path} is a folder, expected a scene file")
    if path.is_file() and path.stat().st_size > max_bytes:
        raise RopePlanningError(f"{path}: {path.stat().st_size / 1e6:.1f} MB is more than a scene file may hold "
                                f"({max_bytes / 1e6:g} MB)")
    try:
        return Scene.load(path)
    except RecursionError:
        raise RopePlanningError(f"{path}: not a scene file (JSON nested too deeply)") from None
