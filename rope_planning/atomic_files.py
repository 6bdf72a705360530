"""Every file the package writes goes through here: written to a temporary name beside the target
and renamed over it, so a failure (a full disk, an exception, a kill) leaves the old file or the new
one, never a torn one, and no temporary file behind.

    atomic_write_text(path, text)                  # pages, JSON, YAML, CSV
    atomic_write_bytes(path, data)                 # chunks, anything already in memory
    with atomic_output(path, "w") as f: ...        # a writer that streams into a file object
    atomic_save(path, lambda tmp: fig.savefig(tmp))  # a library that writes to a path itself

The temporary name keeps the target's suffix (matplotlib and safetensors read the format from it):
``.{stem}.tmp{pid}{suffix}`` in the target's folder, so the rename never crosses file systems.
"""

from __future__ import annotations

import contextlib
import os
import re
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any


_TEMPORARY = re.compile(r"^\..+\.tmp\d+")  # what temporary_name makes: .{stem}.tmp{pid}{suffix}


def temporary_name(path: str | Path) -> Path:
    """The temporary file a write of `path` goes through (same folder, same suffix, hidden)."""
    p = Path(path)
    return p.with_name(f".{p.stem}.tmp{os.getpid()}{p.suffix}")


def is_temporary_name(name: str) -> bool:
    """Whether a file name is one `temporary_name` gives (left behind only by a kill mid-write)."""
    return _TEMPORARY.match(name) is not None


def _fsync(fd: int) -> None:
    with contextlib.suppress(OSError):  # some file systems (and /dev/full) refuse fsync; the rename still orders
        os.fsync(fd)


def atomic_save(path: str | Path, save: Callable[[Path], Any]) -> None:
    """Call `save(tmp)` to write the file at a temporary path, then rename it to `path`. If `save`
    raises (or the rename fails), the temporary file is removed and `path` is left as it was."""
    target = Path(path)
    tmp = temporary_name(target)
    try:
        save(tmp)
        with open(tmp, "rb") as f:
            _fsync(f.fileno())
        os.replace(tmp, target)
    except BaseException as e:
        tmp.unlink(missing_ok=True)
        _raise_naming(e, target)


def _raise_naming(e: BaseException, target: Path) -> None:
    """Re-raise `e`; an OSError that names no file (a full disk mid-write) is made to name `target`."""
    if isinstance(e, OSError) and e.filename is None and e.errno is not None:
        raise OSError(e.errno, e.strerror, str(target)) from e
    raise e


@contextlib.contextmanager
def atomic_output(path: str | Path, mode: str = "w", **open_kwargs: Any) -> Iterator[IO[Any]]:
    """A file object to write `path` through; the file appears (renamed) only when the block ends
    without an exception. `mode` is "w" or "wb"; `open_kwargs` go to `open` (encoding, newline)."""
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_output writes whole files (mode 'w' or 'wb'), not {mode!r}")
    if mode == "w":
        open_kwargs.setdefault("encoding", "utf-8")
    target = Path(path)
    tmp = temporary_name(target)
    try:
        with open(tmp, mode, **open_kwargs) as f:
            yield f
            f.flush()
            _fsync(f.fileno())
        os.replace(tmp, target)
    except BaseException as e:
        tmp.unlink(missing_ok=True)
        _raise_naming(e, target)


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write `data` to `path` atomically (see the module docstring)."""
    with atomic_output(path, "wb") as f:
        f.write(data)


def atomic_write_text(path: str | Path, text: str, encoding: str = "utf-8") -> None:
    """Write `text` to `path` atomically (see the module docstring)."""
    with atomic_output(path, "w", encoding=encoding) as f:
        f.write(text)
