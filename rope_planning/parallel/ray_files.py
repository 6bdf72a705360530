"""Where a private Ray cluster keeps its session files and authentication token: ``RUN/.ray``, or a short
folder in /tmp where that path is too long for Ray's Unix sockets (`private_ray_dir`)."""

from __future__ import annotations

import contextlib
import hashlib
import os
import secrets
import shutil
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from rope_planning.atomic_files import atomic_save


RAY_DIR = ".ray"  # inside a run folder: the private Ray cluster's session files and token
# Ray's Unix sockets are TEMP/session_<date>_<time>_<us>_<pid>/sockets/plasma_store(.N), and a socket path holds
# at most 107 bytes on Linux: with Ray's part at most this long, what is left is the longest usable TEMP.
_RAY_SOCKET_TAIL = len("/session_2026-01-01_00-00-00_000000_4194304/sockets/plasma_store.99")
MAX_RAY_DIR_BYTES = 107 - _RAY_SOCKET_TAIL  # 40
_TOKEN_PATH_ENV = "RAY_AUTH_TOKEN_PATH"
_TOKEN_ENVS = ("RAY_AUTH_TOKEN", _TOKEN_PATH_ENV)  # a token the user gives Ray: used as it is


def _uid() -> int:
    return os.getuid() if hasattr(os, "getuid") else 0  # Windows has no user ids (nor Unix sockets)


def _short_temp_base() -> str:
    base = tempfile.gettempdir()
    return base if len(os.fsencode(base)) <= MAX_RAY_DIR_BYTES - len("/rp-ray-4294967295-0123456789ab") else "/tmp"


def ray_temp_fallback(run_dir: str | Path) -> Path:
    """The short folder a private Ray cluster of a run in `run_dir` uses when ``run_dir/.ray`` is too long:
    ``/tmp/rp-ray-UID-HASH`` (HASH: of the run folder's absolute path; the same folder on resume)."""
    digest = hashlib.sha256(os.fsencode(Path(run_dir).resolve())).hexdigest()[:12]
    return Path(_short_temp_base()) / f"rp-ray-{_uid()}-{digest}"


def _fresh_private_dir(path: Path) -> bool:
    """Make `path` a new, empty folder with mode 0700; a folder of this user already there (left by a run
    stopped by force) is removed first. False where the name is taken by anything else (a name in /tmp
    may have been made by anyone) or cannot be cleared."""
    try:
        if path.is_symlink() or path.exists():
            st = os.lstat(path)
            if not stat.S_ISDIR(st.st_mode) or st.st_uid != _uid():
                return False
            shutil.rmtree(path)
        path.mkdir(mode=0o700)
    except OSError:
        return False
    return True


def private_ray_dir(run_dir: str | Path | None) -> tuple[Path, bool]:
    """Where a private Ray cluster keeps its session files (sockets, logs) and token: ``run_dir/.ray``; or,
    when that absolute path is longer than `MAX_RAY_DIR_BYTES` (Ray's socket paths would not fit), the
    `ray_temp_fallback` (emptied first); or, without `run_dir` (or when that name is taken), a new
    ``rp-ray-UID-PID-XXXXXXXX`` in the system temp folder (``/tmp`` when that path is long too).
    -> (the folder, mode 0700; True where it is temporary: removed when the cluster stops)."""
    if run_dir is not None:
        inside = Path(run_dir).resolve() / RAY_DIR
        if len(os.fsencode(inside)) <= MAX_RAY_DIR_BYTES:
            inside.mkdir(mode=0o700, parents=True, exist_ok=True)
            os.chmod(inside, 0o700)
            return inside, False
        fallback = ray_temp_fallback(run_dir)
        if _fresh_private_dir(fallback):
            return fallback, True
    return Path(tempfile.mkdtemp(prefix=f"rp-ray-{_uid()}-{os.getpid()}-", dir=_short_temp_base())), True


def _write_secret(path: Path, text: str) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as f:
        os.fchmod(fd, 0o600)
        f.write(text)


def _reset_token_cache(ray: Any) -> None:
    loader = getattr(ray._raylet, "AuthenticationTokenLoader", None)  # Ray >= 2.5x; older Rays have no tokens
    if loader is not None and hasattr(loader, "reset_cache"):
        loader.instance().reset_cache()


@contextlib.contextmanager
def private_ray_files(ray: Any, run_dir: str | Path | None) -> Iterator[Path]:
    """The session folder of a private cluster (`private_ray_dir`), holding a fresh token that the
    cluster's processes and this one read (RAY_AUTH_TOKEN_PATH), so that Ray writes no
    ``~/.ray/auth_token``. At the end the variable is restored, the token file removed, and a temporary
    folder removed whole. A token the user set (RAY_AUTH_TOKEN, RAY_AUTH_TOKEN_PATH) is left alone."""
    folder, temporary = private_ray_dir(run_dir)
    token_file = None
    try:
        if not any(os.environ.get(name) for name in _TOKEN_ENVS):
            token_file = folder / "auth_token"
            atomic_save(token_file, lambda tmp: _write_secret(tmp, secrets.token_hex(32)))
            os.environ[_TOKEN_PATH_ENV] = str(token_file)
            _reset_token_cache(ray)  # this process may hold the token of an earlier cluster
        yield folder
    finally:
        if token_file is not None:
            os.environ.pop(_TOKEN_PATH_ENV, None)
            _reset_token_cache(ray)
            token_file.unlink(missing_ok=True)
        if temporary:
            shutil.rmtree(folder, ignore_errors=True)
