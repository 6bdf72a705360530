"""Typed, nested settings read from plain mappings: one mechanism for the model configs (models/config.py)
and the planner config (planning/config.py).

A settings class is a dataclass whose fields are bools, ints, finite floats, strings, lists of them,
`X | None`, or another such dataclass (a section, read from a nested mapping). `from_dict` builds one
from a mapping over a base instance (default: the class's defaults), refusing an unknown key, a section
that is not a mapping and a value of the wrong type, each in one line naming the key (values shown as
bounded previews); `to_dict` is the nested mapping back, in field order; `leaf_paths` lists the dotted
names. The classes themselves check value ranges in `__post_init__`.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from dataclasses import dataclass
from typing import Any

from rope_planning.errors import RopePlanningError
from rope_planning.previews import name_list, preview


class ConfigError(RopePlanningError, ValueError):
    """Settings that cannot be used (unknown key, section that is not a mapping, wrong type or value)."""


@dataclass(frozen=True)
class Wording:
    """The one-line messages of a family of settings. Fields: {section} (the label of the level: the
    top's `top` name or the dotted path of a section), {path} (the dotted key), {names}/{paths} (unknown
    keys, bare or dotted), {known} (that level's keys), {type}, {value} (a bounded preview)."""

    top: str = "config"
    unknown: str = "unknown {section} config key(s): {names}"
    not_mapping: str = "config section {path!r} must be a mapping"
    wrong_type: str = "config {path} must be {type}, got {value}"
    float_name: str = "float"  # how a float field's type is named


def section_types(cls: type) -> dict[str, type]:
    """Fields of `cls` that are sections (dataclass-typed), by name."""
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls)
            if isinstance(hints.get(f.name), type) and dataclasses.is_dataclass(hints[f.name])}


def leaf_paths(cls: type, prefix: str = "") -> tuple[str, ...]:
    """Dotted names of every setting of `cls` in field order (`search.goal_bias`, `train.lr`, ...)."""
    sections = section_types(cls)
    out: list[str] = []
    for f in dataclasses.fields(cls):
        out += leaf_paths(sections[f.name], f"{prefix}{f.name}.") if f.name in sections else [prefix + f.name]
    return tuple(out)


def type_ok(value: Any, hint: Any) -> bool:
    """`value` has type `hint`: ints (not bools) for int, finite numbers for float, lists item by item."""
    origin = typing.get_origin(hint)
    if origin in (types.UnionType, typing.Union):
        return any(type_ok(value, h) for h in typing.get_args(hint))
    if hint is type(None):
        return value is None
    if origin is list:
        (item,) = typing.get_args(hint)
        return isinstance(value, list) and all(type_ok(v, item) for v in value)
    if hint is bool:
        return isinstance(value, bool)
    if hint is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if hint is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if hint is str:
        return isinstance(value, str)
    return True  # sections are checked on their own


def check_types(cls: type, values: dict[str, Any], prefix: str = "", wording: Wording = Wording()) -> None:
    """Every value of `values` (fields of `cls`, not sections) has its field's type, else one line."""
    hints = typing.get_type_hints(cls)
    for key, value in values.items():
        hint = hints.get(key)
        if hint is not None and not type_ok(value, hint):
            shown = hint.__name__ if isinstance(hint, type) else str(hint).replace("typing.", "")
            raise ConfigError(wording.wrong_type.format(path=f"{prefix}{key}", value=preview(value),
                                                        type=wording.float_name if shown == "float" else shown))


def from_dict(cls: type, data: Any, base: Any = None, wording: Wording = Wording(), prefix: str = "") -> Any:
    """An instance of `cls`: `base` (default `cls()`) with the settings of mapping `data` replaced;
    a section's mapping replaces settings of the base's section (absent or None: the base's section)."""
    label = wording.top if not prefix else prefix.rstrip(".")
    if not isinstance(data, dict):
        raise ConfigError(wording.not_mapping.format(path=label, section=label, value=preview(data)))
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(map(str, set(data) - set(names)))
    if unknown:
        raise ConfigError(wording.unknown.format(section=label, names=name_list(unknown),
                                                 paths=name_list(prefix + k for k in unknown), known=", ".join(names)))
    base = cls() if base is None else base
    sections = section_types(cls)
    plain = {k: v for k, v in data.items() if k not in sections}
    check_types(cls, plain, prefix, wording)
    nested = {k: from_dict(sections[k], v, getattr(base, k), wording, f"{prefix}{k}.")
              for k, v in data.items() if k in sections and v is not None}
    return dataclasses.replace(base, **plain, **nested)


def to_dict(settings: Any) -> dict[str, Any]:
    """The nested mapping of a settings instance, in field order (lists copied)."""
    return dataclasses.asdict(settings)
