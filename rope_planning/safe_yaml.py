"""The one way the package reads YAML a user can hand it (planner and model configs, `--set` values,
training runs' config.yaml): bounded before anything is built from it.

`yaml.safe_load` builds objects only of plain types, but it still expands anchors and aliases (a
400-byte "billion laughs" file stands for 10^9 strings, harmless until something walks it, such as
the repr of an error message) and takes seconds per megabyte in Python. Here a document is first
screened from the parser's events (libyaml's C parser when present): anchors and aliases are
refused, as are more than MAX_YAML_VALUES values, nesting deeper than MAX_YAML_DEPTH and numbers of
more than MAX_NUMBER_DIGITS digits, each in one line naming the source and the line; files over
MAX_YAML_BYTES are refused before they are read. The package's own YAML (written by
`yaml.safe_dump` of plain dicts) never holds an anchor.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

from rope_planning.errors import RopePlanningError

MAX_YAML_BYTES = 4_000_000
MAX_YAML_VALUES = 200_000  # scalars and collections; a run's config.yaml holds its validation indices
MAX_YAML_DEPTH = 50
MAX_NUMBER_DIGITS = 1000

NEWLINE = b"\n"
_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
_LONG_NUMBER = re.compile(r"[-+]?[0-9_.eE+-]{%d,}" % (MAX_NUMBER_DIGITS + 1))


class YamlError(RopePlanningError, ValueError):
    """A YAML document the package refuses to read (syntax, aliases, size), in one line."""


def _screen(text: str, source: str, syntax: str, lines: bool = True) -> None:
    """Walk the document's events once; YamlError at the first anchor, alias, excess or syntax error."""

    def _line(mark: Any) -> str:
        return f" line {mark.line + 1}" if lines and mark is not None else ""

    depth = values = 0
    try:
        for event in yaml.parse(text, Loader=_LOADER):
            if isinstance(event, yaml.AliasEvent) or getattr(event, "anchor", None) is not None:
                raise YamlError(f"{source}{_line(event.start_mark)}: YAML anchors and aliases (&name, *name) "
                                f"are not accepted; write the values out")
            if isinstance(event, (yaml.ScalarEvent, yaml.SequenceStartEvent, yaml.MappingStartEvent)):
                values += 1
                if values > MAX_YAML_VALUES:
                    raise YamlError(f"{source}{_line(event.start_mark)}: more than {MAX_YAML_VALUES} values, "
                                    f"more than a config holds")
            if isinstance(event, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
                depth += 1
                if depth > MAX_YAML_DEPTH:
                    raise YamlError(f"{source}{_line(event.start_mark)}: nested deeper than {MAX_YAML_DEPTH} "
                                    f"levels")
            elif isinstance(event, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
                depth -= 1
            elif isinstance(event, yaml.ScalarEvent) and not event.style and _LONG_NUMBER.fullmatch(event.value):
                raise YamlError(f"{source}{_line(event.start_mark)}: a number of more than {MAX_NUMBER_DIGITS} "
                                f"digits")
    except yaml.MarkedYAMLError as e:
        problem = " ".join(str(e.problem or e.context or "syntax error").split())
        raise YamlError(f"{source}{_line(e.problem_mark)}: not valid {syntax} ({problem})") from None
    except yaml.YAMLError as e:
        raise YamlError(f"{source}: not valid {syntax} ({' '.join(str(e).split())[:200]})") from None


def load_yaml_text(text: str, source: str, syntax: str = "YAML", lines: bool = True) -> Any:
    """The value of the YAML document `text` (plain types only; None when empty), or YamlError naming
    `source` (a file name, "override 'k=v'") and, with `lines`, the line. `syntax` names the format."""
    if len(text) > MAX_YAML_BYTES:
        raise YamlError(f"{source}: {len(text)} characters, more than a config can be ({MAX_YAML_BYTES})")
    _screen(text, source, syntax, lines)
    try:
        return yaml.load(text, Loader=_LOADER)
    except yaml.YAMLError as e:  # the screen saw the same parse; kept for a constructor's complaint
        raise YamlError(f"{source}: not valid {syntax} ({' '.join(str(e).split())[:200]})") from None
    except (ValueError, RecursionError) as e:
        raise YamlError(f"{source}: a value cannot be read ({' '.join(str(e).split())[:120]})") from None


def load_yaml_file(path: str | Path, source: str | None = None, syntax: str = "YAML") -> Any:
    """`load_yaml_text` of the file at `path`, refusing a folder, a file over MAX_YAML_BYTES and one that
    is not UTF-8 text before parsing, each in one line naming `source` (default: the path)."""
    path = Path(path)
    source = source or str(path)
    try:
        if path.is_dir():
            raise YamlError(f"{source}: is a folder, not a file")
        size = path.stat().st_size
        if size > MAX_YAML_BYTES:
            raise YamlError(f"{source}: {size / 1e6:.1f} MB, larger than a config can be "
                            f"({MAX_YAML_BYTES / 1e6:.0f} MB)")
        with path.open("rb") as f:
            data = f.read(MAX_YAML_BYTES + 1)
    except FileNotFoundError:
        raise YamlError(f"{source}: file not found") from None
    except OSError as e:
        raise YamlError(f"{source}: cannot read it ({e.strerror or e})") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise YamlError(f"{source}{_bad_byte_line(data)}: not text (UTF-8)") from None
    return load_yaml_text(text, source, syntax)


def _bad_byte_line(data: bytes) -> str:
    """' line N' of the first byte that is not UTF-8."""
    try:
        data.decode("utf-8")
    except UnicodeDecodeError as e:
        return f" line {data[: e.start].count(NEWLINE) + 1}"
    return ""
