"""Bounded previews of user values for one-line error messages.

A value read from a file can be huge (a list of a million numbers, a string of megabytes, a structure
that YAML aliases make exponentially large): `preview` shows its start, built with `reprlib` limits so
that only what is shown is ever visited, never the whole value.
"""

from __future__ import annotations

import reprlib
from collections.abc import Iterable
from typing import Any

PREVIEW_CHARS = 60  # the longest preview, in characters


class _Preview(reprlib.Repr):
    """`reprlib.Repr` with small limits, and no decimal conversion of huge integers (slow, and refused
    by Python above 4300 digits)."""

    def __init__(self) -> None:
        super().__init__()
        self.maxlevel = 3
        self.maxlist = self.maxtuple = self.maxset = self.maxfrozenset = self.maxdeque = self.maxarray = 5
        self.maxdict = 4
        self.maxstring = 40
        self.maxlong = 40
        self.maxother = 40

    def repr_int(self, x: int, level: int) -> str:
        if x.bit_length() > 128:
            return f"<a {x.bit_length()}-bit integer>"
        return super().repr_int(x, level)

    def repr_dict(self, x: dict, level: int) -> str:  # reprlib sorts every key first: take the first few only
        if not x:
            return "{}"
        if level <= 0:
            return "{...}"
        pieces = []
        for i, (k, v) in enumerate(x.items()):
            if i == self.maxdict:
                pieces.append("...")
                break
            pieces.append(f"{self.repr1(k, level - 1)}: {self.repr1(v, level - 1)}")
        return "{" + ", ".join(pieces) + "}"


_REPR = _Preview()


def preview(value: Any, limit: int = PREVIEW_CHARS) -> str:
    """A repr of `value` of at most `limit` characters (`[1, 2, 3, 4, 5, ...]`, `'abc...'`)."""
    try:
        text = _REPR.repr(value)
    except Exception:  # a user object whose __repr__ fails: its type is all a message needs
        text = f"<{type(value).__name__}>"
    text = " ".join(text.split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def name_list(names: Iterable[Any], limit: int = 5, chars: int = 40) -> str:
    """`a, b, c and 12 more`: at most `limit` names, each cut to `chars` characters (for unknown keys)."""
    names = list(names)
    shown = [" ".join(n.split()) if isinstance(n, str) else preview(n, chars) for n in names[:limit]]
    shown = [s if len(s) <= chars else s[: chars - 3] + "..." for s in shown]
    more = len(names) - len(shown)
    return ", ".join(shown) + (f" and {more} more" if more > 0 else "")
