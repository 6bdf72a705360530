"""One-way imports between the package's layers (docs/architecture.md): a module imports only from
its own package or a lower layer, at module level and inside functions alike. Read from the source
(ast), so it needs no heavy imports and catches a lazy upward import too."""

import ast
from pathlib import Path

import pytest

import rope_planning

ROOT = Path(rope_planning.__file__).parent

# Lowest first; a package may import any package of a lower layer, none of its own layer or above.
LAYERS = [
    {"errors", "version", "configs", "atomic_files", "previews"},
    {"shipped_files", "parallel", "run_folders", "safe_yaml", "typed_config"},
    {"geometry"},
    {"tasks"},
    {"sim"},
    {"scenes"},
    {"data"},
    {"models"},
    {"planning", "learning"},  # each imports models, never the other
    {"benchmark"},
    {"viz"},
    {"envs"},
    {"cli"},
    {"__init__", "__main__"},
]
LAYER = {pkg: i for i, layer in enumerate(LAYERS) for pkg in layer}

# Deliberate upward imports, each inside a function: (module, imported package) -> why.
EXCEPTIONS: dict[tuple[str, str], str] = {}


def _package(path: Path) -> str:
    rel = path.relative_to(ROOT).parts
    return rel[0] if len(rel) > 1 else rel[0].removesuffix(".py")


def _imported_packages(path: Path) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module] if node.module != "rope_planning" else [f"rope_planning.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        else:
            continue
        found |= {n.split(".")[1] for n in names if n.startswith("rope_planning.")}
    return found


def _violations() -> list[str]:
    bad = []
    for path in sorted(ROOT.rglob("*.py")):
        pkg = _package(path)
        for target in _imported_packages(path) - {pkg}:
            module = str(path.relative_to(ROOT))
            if LAYER[target] >= LAYER[pkg] and (module, target) not in EXCEPTIONS:
                bad.append(f"{module} ({pkg}, layer {LAYER[pkg]}) imports {target} (layer {LAYER[target]})")
    return bad


def test_every_package_has_a_layer():
    packages = {_package(p) for p in ROOT.rglob("*.py")}
    assert packages <= set(LAYER), sorted(packages - set(LAYER))


def test_imports_go_down_the_layers_only():
    assert _violations() == []


def test_models_are_split_by_use():
    """What `plan` loads (models) imports nothing of how it is made (learning), and the planner
    imports no learning code; learning builds on models."""
    for pkg, forbidden in (("models", "learning"), ("planning", "learning"), ("learning", "planning")):
        users = [str(p.relative_to(ROOT)) for p in (ROOT / pkg).rglob("*.py") if forbidden in _imported_packages(p)]
        assert users == [], (pkg, forbidden, users)
    assert "models" in _imported_packages(ROOT / "learning" / "dynamics_training.py")  # the check sees a real one
    assert not any(p.stem.endswith(("_training", "_evaluation")) for p in (ROOT / "models").glob("*.py"))


def test_exceptions_are_still_needed():
    for module, target in EXCEPTIONS:
        assert target in _imported_packages(ROOT / module), (module, target)


@pytest.mark.parametrize("source, expected", [
    ("from rope_planning.planning.trial import run_trial", {"planning"}),
    ("def f():\n    import rope_planning.benchmark.report as r", {"benchmark"}),
    ("from rope_planning import models, tasks", {"models", "tasks"}),
    ("from . import sibling\nimport numpy", set()),
])
def test_the_scanner_sees_module_level_and_lazy_imports(tmp_path, source, expected):
    f = tmp_path / "m.py"
    f.write_text(source)
    assert _imported_packages(f) == expected


def _imported_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    return {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names} | {
        n.module.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module and not n.level}


def test_the_task_layer_needs_no_simulator():
    """Task facts and action feasibility (tasks/feasibility.py) import no MuJoCo."""
    users = [str(p.relative_to(ROOT)) for p in (ROOT / "tasks").rglob("*.py") if "mujoco" in _imported_modules(p)]
    assert users == []
    assert "mujoco" in _imported_modules(ROOT / "sim" / "rope_env.py")  # the check sees a real one
