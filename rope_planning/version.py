"""The package version, and `provenance()`: what code produced a result (stored in run.json sessions, every
trials line, `plan --record` files and dataset manifests)."""

from __future__ import annotations

import functools
import os
import sys
from pathlib import Path
from typing import Any

__version__ = "0.1.0"

LIBRARIES = ("mujoco", "ompl", "torch")  # the libraries whose versions change results
GIT_TIMEOUT_S = 2.0


def provenance() -> dict[str, Any]:
    """``{"package_version", "git_revision", "git_dirty", "mujoco", "ompl", "torch"}``: the package
    version; when the package runs from a git checkout, its HEAD commit (40 hex digits) and whether
    tracked files differ from it (else both None); each library's installed version (None: not
    installed). Computed once per process (git runs at most once, for at most GIT_TIMEOUT_S); imports
    none of the libraries."""
    return dict(_provenance())


def checkout_root() -> Path | None:
    """The checkout this package is imported from (the folder holding its pyproject.toml or .git), or
    None for an installed package."""
    root = Path(__file__).resolve().parent.parent
    return root if (root / "pyproject.toml").is_file() or (root / ".git").exists() else None


@functools.lru_cache(maxsize=1)
def _provenance() -> tuple[tuple[str, Any], ...]:
    root = checkout_root()
    revision, dirty = (None, None) if root is None else _git_state(root)
    return (("package_version", __version__), ("git_revision", revision), ("git_dirty", dirty),
            *((name, _library_version(name)) for name in LIBRARIES))


def _library_version(name: str) -> str | None:
    from importlib import metadata

    try:
        return metadata.version(name)  # the installed distribution's: never imports the library
    except metadata.PackageNotFoundError:
        module = sys.modules.get(name)  # imported from elsewhere (a source build on sys.path)
        version = getattr(module, "__version__", None)
        return version if isinstance(version, str) else None


def _git_state(root: Path) -> tuple[str | None, bool | None]:
    """(HEAD commit, dirty) of the checkout at `root` (the folder holding the package and a .git), or
    (None, None) where it is no checkout (an installed package) or git is missing, slow or failing."""
    if not (root / ".git").exists() or not (root / "pyproject.toml").is_file():
        return None, None
    import subprocess

    # GIT_OPTIONAL_LOCKS=0: `git status` must not take the index lock (it would refresh the index on disk)
    env = {**os.environ, "GIT_OPTIONAL_LOCKS": "0", "LC_ALL": "C"}
    try:
        done = subprocess.run(["git", "-C", str(root), "status", "--porcelain=v2", "--branch", "--untracked-files=no"],
                              capture_output=True, text=True, timeout=GIT_TIMEOUT_S, env=env,
                              stdin=subprocess.DEVNULL, check=False)
    except (OSError, subprocess.SubprocessError):
        return None, None
    if done.returncode != 0:
        return None, None
    lines = done.stdout.splitlines()
    heads = [line.split()[2] for line in lines if line.startswith("# branch.oid ")]
    if not heads or len(heads[0]) not in (40, 64) or not all(c in "0123456789abcdef" for c in heads[0]):
        return None, None  # "(initial)": no commit yet
    return heads[0], any(not line.startswith("#") for line in lines)
