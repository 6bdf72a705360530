"""Where the shipped files are: default models, test-scene suites and demo scenes.

The rule: they live in the package folder `rope_planning/shipped/`. In a checkout that folder is a
symbolic link to the repository's `data/` (where scripts/build_models.py and scripts/make_suites.py
write them); a wheel (`pip install .`) holds real copies (pyproject `package-data`), so an installed
package finds them from any working directory without a checkout.

    shipped/models/<task>/{dynamics,classifier,recovery,full_dynamics}/   default models per task
    shipped/suites/<name>/{suite.json,scene_NNN.json}                    test-scene suites
    shipped/scenes/demo_<task>.json                                       demo scenes

Each is also named on the command line by its shipped name (`rope-planning shipped` lists them):
a scene `demo_dragging` or `SUITE/scene_NNN` (`dragging_quick/scene_000`), models `dragging` (or one
run, `dragging/classifier`), a suite `dragging_quick`. A path that exists always wins over a name.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from rope_planning.errors import RopePlanningError

SHIPPED_DIR = (Path(__file__).resolve().parent / "shipped").resolve()  # a checkout: its data/ folder


def shipped_path(*parts: str) -> Path:
    """`SHIPPED_DIR / parts...` (not checked: callers report a missing file in their own words)."""
    return SHIPPED_DIR.joinpath(*parts)


def shipped_suite_names() -> list[str]:
    """Names of the suites shipped in `shipped/suites/` (folders holding a suite.json)."""
    root = shipped_path("suites")
    return sorted(p.parent.name for p in root.glob("*/suite.json")) if root.is_dir() else []


def resolve_suite(text: str | Path) -> Path:
    """A suite folder: `text` as a path when it exists, else the shipped suite of that name
    (`rope-planning benchmark --suite dragging_quick` works from any directory)."""
    path = Path(text)
    if path.exists() or path.parent != Path("."):
        return path
    shipped = shipped_path("suites", str(text))
    if shipped.is_dir():
        return shipped
    raise RopePlanningError(f"no suite folder {text} here, and no shipped suite of that name (shipped: "
                            f"{', '.join(shipped_suite_names()) or 'none'})")


@dataclass(frozen=True)
class ShippedItem:
    """One shipped thing: its command-line `name`, `kind` (scene, suite, models), a short `what`, its `path`."""

    name: str
    kind: str
    what: str
    path: Path


def _folders(*parts: str) -> list[Path]:
    root = shipped_path(*parts)
    return sorted(p for p in root.iterdir() if p.is_dir()) if root.is_dir() else []


def shipped_scene_names() -> list[str]:
    """Names of the demo scenes in `shipped/scenes/` (`demo_dragging`, ...)."""
    root = shipped_path("scenes")
    return sorted(p.stem for p in root.glob("*.json")) if root.is_dir() else []


def shipped_models_names() -> list[str]:
    """Names of the shipped model folders (one per task: `dragging`, `dual`)."""
    return [p.name for p in _folders("models")]


def _name_error(kind: str, text: str, names: list[str], more: str = "") -> RopePlanningError:
    return RopePlanningError(f"{kind} not found: {text} (nor a shipped name: {', '.join(names) or 'none'}{more}; "
                             "see rope-planning shipped)")


def resolve_scene(text: str | Path) -> Path:
    """A scene file: `text` when that path exists, else the shipped scene of that name: `demo_dragging`
    (shipped/scenes/demo_dragging.json) or `SUITE/scene_NNN` (a scene of a shipped suite); `.json` may be given."""
    path = Path(text)
    if path.exists():
        return path
    name = str(text).removesuffix(".json")
    for candidate in (shipped_path("scenes", f"{name}.json"), shipped_path("suites", f"{name}.json")):
        if ".." not in Path(name).parts and candidate.is_file():
            return candidate
    raise _name_error("file", str(text), shipped_scene_names(),
                      f", or SUITE/scene_NNN of a shipped suite: {', '.join(shipped_suite_names()) or 'none'}")


def resolve_models(text: str | Path) -> Path:
    """A models folder (or one model run / checkpoint): `text` when that path exists, else the shipped
    models of that name: `dragging` (all of the task's models) or `dragging/classifier` (one run)."""
    path = Path(text)
    if path.exists():
        return path
    candidate = shipped_path("models", str(text))
    if ".." not in path.parts and str(text) and candidate.exists():
        return candidate
    raise _name_error("models folder", str(text), shipped_models_names(), ", or one run of them such as "
                      "dragging/classifier")


def shipped_items() -> list[ShippedItem]:
    """Everything shipped, by kind: demo scenes, suites (with their scene count), model folders (their runs)."""
    items = [ShippedItem(n, "scene", "demo scene (rope-planning demo)", shipped_path("scenes", f"{n}.json"))
             for n in shipped_scene_names()]
    for name in shipped_suite_names():
        scenes = sorted(shipped_path("suites", name).glob("scene_*.json"))
        first = f"{name}/{scenes[0].stem}" if scenes else ""
        items.append(ShippedItem(name, "suite", f"test-scene suite, {len(scenes)} scenes"
                                 + (f" (one by name: {first})" if first else ""), shipped_path("suites", name)))
    for name in shipped_models_names():
        runs = ", ".join(p.name for p in _folders("models", name))
        items.append(ShippedItem(name, "models", f"default models of the {name} task ({runs})",
                                 shipped_path("models", name)))
    return items
