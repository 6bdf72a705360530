"""An append-only JSON-lines file of finished trials that survives being killed mid-write.

Every entry is written as one ``json + "\\n"`` in a single write, then flushed and fsynced, so
after a crash the file holds complete lines plus at most one partial last line (no newline). That
partial line is ignored on reading and cut off before the next append; a complete line that does
not parse is real corruption and is reported with its line number.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from rope_planning.errors import RopePlanningError


class TrialLogError(RopePlanningError):
    """A results file that cannot be read (corrupt line, not a JSON object)."""


class TrialLog:
    """`path`: the ``.jsonl`` file; created on the first append."""

    def __init__(self, path: str | Path):
        self.path = Path(path)

    def _complete_bytes(self) -> bytes:
        """The file's content up to and including its last newline (b'' if absent)."""
        if not self.path.exists():
            return b""
        data = self.path.read_bytes()
        return data[: data.rfind(b"\n") + 1]

    def read(self) -> list[dict[str, Any]]:
        """All complete entries, in file order; a partial last line is skipped."""
        return [entry for _, entry in self.read_numbered()]

    def read_numbered(self) -> list[tuple[int, dict[str, Any]]]:
        """(line number from 1, entry) of every complete entry, in file order."""
        entries = []
        for lineno, line in enumerate(self._complete_bytes().splitlines(), start=1):
            if not line.strip():
                continue
            try:
                entry = json.loads(line.decode("utf-8"))
            except UnicodeDecodeError:
                raise TrialLogError(f"{self.path}:{lineno}: corrupt line, not text (UTF-8)") from None
            except json.JSONDecodeError as e:
                raise TrialLogError(f"{self.path}:{lineno}: corrupt line, not JSON ({e.msg} at column {e.colno})") \
                    from None
            except (RecursionError, ValueError):  # nested too deeply; an integer of over 4300 digits
                raise TrialLogError(f"{self.path}:{lineno}: corrupt line, JSON nested too deeply or a number "
                                    f"too long") from None
            if not isinstance(entry, dict):
                raise TrialLogError(f"{self.path}:{lineno}: expected a JSON object")
            entries.append((lineno, entry))
        return entries

    def repair(self) -> int:
        """Cut a partial last line left by a crash; returns the number of bytes removed."""
        if not self.path.exists():
            return 0
        size = self.path.stat().st_size
        keep = len(self._complete_bytes())
        if keep < size:
            with open(self.path, "r+b") as f:
                f.truncate(keep)
                os.fsync(f.fileno())
        return size - keep

    def append(self, entry: dict[str, Any]) -> None:
        """Write one entry durably (flush + fsync) before returning."""
        line = json.dumps(entry, separators=(",", ":"), allow_nan=True) + "\n"
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with open(self.path, "ab") as f:
            f.write(line.encode())
            f.flush()
            os.fsync(f.fileno())
