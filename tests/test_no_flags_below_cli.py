"""No layer below `cli` names a command-line flag in its strings (docs/architecture.md, import rule 3):
errors there state facts, and cli/error_advice.py words the advice with the flags. Read from the
source (ast), docstrings and comments aside."""

import ast
import re
from pathlib import Path

import pytest

import rope_planning
from rope_planning.cli.error_advice import cli_message
from rope_planning.data.dataset_format import DatasetFolderError, DatasetShrinkError
from rope_planning.errors import OutputFolderError
from rope_planning.learning.run_paths import DependencyRunError
from rope_planning.models.devices import NoCudaError

ROOT = Path(rope_planning.__file__).parent
FLAG = re.compile(r"(?<![\w-])--(\{|[a-z][a-z0-9-]*)")
# Modules that build a command line of their own (not rope-planning's): module -> why.
OWN_COMMAND_LINE = {"viz/meshcat_server.py": "starts itself as a subprocess with its own flags",
                    "version.py": "runs `git status` with git's own flags (provenance)"}


def _docstrings(tree: ast.AST) -> set[int]:
    ids = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                ids.add(id(first.value))
    return ids


def flags_in(source: str) -> list[tuple[int, str]]:
    """(line, flag) of every flag named in a string literal of `source` (f-strings: their text with
    "{}" for each field, so f"--{name}" counts)."""
    tree = ast.parse(source)
    skip = _docstrings(tree)
    inside_fstrings = {id(v) for n in ast.walk(tree) if isinstance(n, ast.JoinedStr) for v in n.values}
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.JoinedStr):
            text = "".join(v.value if isinstance(v, ast.Constant) else "{}" for v in node.values)
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in skip | inside_fstrings:
            text = node.value
        else:
            continue
        found += [(node.lineno, m.group(0)) for m in FLAG.finditer(text)]
    return found


def test_the_check_finds_flags_in_strings_but_not_in_docstrings_or_comments():
    source = '''
"""Module doc naming --out is fine."""
def f(name):
    """So is --overwrite here."""
    # and --here
    a = "pass --dynamics RUN"
    b = f"pass --{name} RUN"
    c = "x -- y, a-b--c, 3--4"
    return a, b, c
'''
    assert flags_in(source) == [(6, "--dynamics"), (7, "--{")]


def test_no_module_below_cli_names_a_flag():
    bad = []
    for path in sorted(ROOT.rglob("*.py")):
        rel = path.relative_to(ROOT).as_posix()
        if rel.startswith("cli/") or rel in OWN_COMMAND_LINE:
            continue
        bad += [f"{rel}:{line}: {flag}" for line, flag in flags_in(path.read_text())]
    assert not bad, "flags named below cli (word them in cli/error_advice.py):\n" + "\n".join(bad)


@pytest.mark.parametrize("error, line", [
    (OutputFolderError("/r is a file; a training run needs a directory", "/r", "directory"),
     "--out /r is a file; a training run needs a directory"),
    (OutputFolderError("/r is not empty and holds no training run", "/r", "empty_or_overwrite"),
     "/r is not empty and holds no training run; choose an empty --out or pass --overwrite"),
    (OutputFolderError("/r holds a run with other settings (seed is 0 there, 1 now)", "/r", "same_or_new"),
     "/r holds a run with other settings (seed is 0 there, 1 now); use the same settings to resume, or a new --out"),
    (DatasetFolderError("/d already holds a different dataset (generator differs)", "/d", "another_or_delete"),
     "/d already holds a different dataset (generator differs); choose another --out or delete it"),
    (DatasetShrinkError("/d", 40, 20),
     "/d holds a dataset of 40 trajectories; --trajectories 20 would shrink it (choose another --out)"),
    (DependencyRunError("the dynamics run /x that /r was trained against is missing", "dynamics"),
     "the dynamics run /x that /r was trained against is missing: pass --dynamics RUN"),
    (NoCudaError("device 'cuda': CUDA is not available on this machine (torch 2)"),
     "device 'cuda': CUDA is not available on this machine (torch 2); use --device cpu"),
])
def test_the_cli_words_the_advice_as_before(error, line):
    assert cli_message(error) == line
    assert not FLAG.search(str(error))  # the error itself states facts only
