"""Size limits of the package's code (issue 21): no function over 60 lines, no module over 300 lines, no
function over 8 parameters (self and cls not counted; group more into a value object). Read from the
source (ast), like tests/test_import_layers.py, so a breach names its file:line."""

import ast
from pathlib import Path

import rope_planning

ROOT = Path(rope_planning.__file__).parent
MAX_FUNCTION_LINES = 60
MAX_MODULE_LINES = 300
MAX_PARAMETERS = 8


def _parameters(node: ast.FunctionDef | ast.AsyncFunctionDef) -> list[str]:
    a = node.args
    names = [p.arg for p in a.posonlyargs + a.args + a.kwonlyargs]
    names += [p.arg for p in (a.vararg, a.kwarg) if p is not None]
    return [n for n in names if n not in ("self", "cls")]


def _functions(tree: ast.AST):
    return [n for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))]


def size_breaches(root: Path = ROOT) -> list[str]:
    """Each breach as ``file:line what``, for every module under `root`."""
    bad = []
    for path in sorted(root.rglob("*.py")):
        name = str(path.relative_to(root.parent))
        text = path.read_text()
        n_lines = len(text.splitlines())
        if n_lines > MAX_MODULE_LINES:
            bad.append(f"{name}:1 module of {n_lines} lines (limit {MAX_MODULE_LINES})")
        for fn in _functions(ast.parse(text)):
            length = fn.end_lineno - fn.lineno + 1
            if length > MAX_FUNCTION_LINES:
                bad.append(f"{name}:{fn.lineno} {fn.name} has {length} lines (limit {MAX_FUNCTION_LINES})")
            n_params = len(_parameters(fn))
            if n_params > MAX_PARAMETERS:
                bad.append(f"{name}:{fn.lineno} {fn.name} has {n_params} parameters (limit {MAX_PARAMETERS})")
    return bad


def test_no_function_module_or_signature_over_the_limits():
    assert size_breaches() == []


def test_the_scan_names_each_breach_by_file_and_line(tmp_path):
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    body = "\n".join(f"    x{i} = {i}" for i in range(60))
    method = "class C:\n    def m(self, a, b, c, d, e, f, g, h, *, i):\n        pass\n"
    (pkg / "long.py").write_text(f"def long_one():\n{body}\n\n\n{method}" + "\n" * 240)
    (pkg / "ok.py").write_text("def fine(self, a, b, c, d, e, f, g, h):\n    pass\n")
    assert size_breaches(pkg) == [
        "pkg/long.py:1 module of 306 lines (limit 300)",
        "pkg/long.py:1 long_one has 61 lines (limit 60)",
        "pkg/long.py:65 m has 9 parameters (limit 8)",
    ]
