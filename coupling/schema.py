"""Typed, validated configuration sections.

Every ``case.toml`` section is a frozen dataclass whose fields carry their default, unit,
documentation and allowed values in ``field(metadata=...)``. :func:`build_section` turns a TOML
table into such a dataclass, rejecting unknown keys, wrong types and out-of-range values with a
:class:`ConfigError` that names the key, the value and what is allowed. Defaults therefore live in
exactly one place: the dataclass definition.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from dataclasses import MISSING, field
from typing import Any


class ConfigError(ValueError):
    """A case configuration is invalid. The message is one paragraph meant for the user."""


def option(
    default: Any,
    doc: str,
    *,
    unit: str = "",
    choices: tuple | None = None,
    minimum: float | None = None,
    maximum: float | None = None,
    exclusive_minimum: bool = False,
) -> Any:
    """Declare a configuration field with its default, documentation and constraints."""
    metadata = {
        "doc": doc,
        "unit": unit,
        "choices": choices,
        "minimum": minimum,
        "maximum": maximum,
        "exclusive_minimum": exclusive_minimum,
    }
    if isinstance(default, list | dict):
        return field(default_factory=lambda: _freeze(default), metadata=metadata)
    return field(default=default, metadata=metadata)


def subsection(cls: type, doc: str) -> Any:
    """Declare a nested section (a TOML sub-table) built from its own dataclass defaults."""
    return field(default_factory=cls, metadata={"doc": doc, "section": cls})


def _freeze(value: Any) -> Any:
    if isinstance(value, list):
        return tuple(_freeze(v) for v in value)
    return value


def _type_name(tp: Any) -> str:
    origin = typing.get_origin(tp)
    if origin in (types.UnionType, typing.Union):
        return " or ".join(_type_name(a) for a in typing.get_args(tp))
    if origin is tuple:
        args = typing.get_args(tp)
        inner = _type_name(args[0]) if args else "value"
        return f"array of {inner}"
    return getattr(tp, "__name__", str(tp))


def _coerce(value: Any, tp: Any, key: str) -> Any:
    """Check ``value`` against the annotation ``tp``; ints are accepted where floats are."""
    origin = typing.get_origin(tp)
    if origin in (types.UnionType, typing.Union):
        for arg in typing.get_args(tp):
            try:
                return _coerce(value, arg, key)
            except ConfigError:
                continue
        raise ConfigError(
            f"Key '{key}' has value {value!r} of type {type(value).__name__}; "
            f"expected {_type_name(tp)}."
        )
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise ConfigError(
                f"Key '{key}' has value {value!r}; expected an array ({_type_name(tp)})."
            )
        args = typing.get_args(tp)
        inner = args[0] if args else Any
        return tuple(_coerce(v, inner, f"{key}[{i}]") for i, v in enumerate(value))
    if tp is Any:
        return _freeze(value)
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(
                f"Key '{key}' has value {value!r} of type {type(value).__name__}; "
                "expected a number."
            )
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(
                f"Key '{key}' has value {value!r} of type {type(value).__name__}; "
                "expected an integer."
            )
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"Key '{key}' has value {value!r}; expected true or false.")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"Key '{key}' has value {value!r}; expected a string.")
        return value
    raise ConfigError(f"Key '{key}': unsupported type {tp!r} in the schema.")


def _check_range(value: Any, meta: dict, key: str) -> None:
    choices = meta.get("choices")
    if choices is not None and value not in choices:
        allowed = ", ".join(repr(c) for c in choices)
        raise ConfigError(f"Key '{key}' has value {value!r}; allowed values are {allowed}.")
    values = value if isinstance(value, tuple) else (value,)
    for v in values:
        if not isinstance(v, int | float) or isinstance(v, bool):
            continue
        lo, hi = meta.get("minimum"), meta.get("maximum")
        unit = f" {meta['unit']}" if meta.get("unit") else ""
        if lo is not None:
            if meta.get("exclusive_minimum") and not v > lo:
                raise ConfigError(
                    f"Key '{key}' has value {value!r}; it must be greater than {lo}{unit}."
                )
            if not meta.get("exclusive_minimum") and v < lo:
                raise ConfigError(
                    f"Key '{key}' has value {value!r}; it must be at least {lo}{unit}."
                )
        if hi is not None and v > hi:
            raise ConfigError(f"Key '{key}' has value {value!r}; it must be at most {hi}{unit}.")


def build_section(cls: type, table: dict | None, prefix: str) -> Any:
    """Build the dataclass ``cls`` from a TOML table, validating every key.

    Parameters
    ----------
    cls:
        A dataclass declared with :func:`option` and :func:`subsection` fields.
    table:
        The parsed TOML table (or ``None`` for all defaults).
    prefix:
        The dotted name of the section, used in error messages (``"fluid"``).
    """
    table = dict(table or {})
    hints = typing.get_type_hints(cls)
    known = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(table) - set(known))
    if unknown:
        allowed = ", ".join(sorted(known))
        names = ", ".join(f"'{prefix}.{k}'" for k in unknown)
        raise ConfigError(
            f"Unknown key {names} in section [{prefix}]. The keys allowed there are: {allowed}."
        )
    values = {}
    for name, f in known.items():
        key = f"{prefix}.{name}"
        section_cls = f.metadata.get("section")
        if section_cls is not None:
            sub = table.get(name)
            if sub is not None and not isinstance(sub, dict):
                raise ConfigError(f"Key '{key}' must be a table (section [{key}]), got {sub!r}.")
            values[name] = build_section(section_cls, sub, key)
            continue
        if name in table:
            value = _coerce(table[name], hints[name], key)
        elif f.default is not MISSING:
            value = f.default
        elif f.default_factory is not MISSING:
            value = f.default_factory()
        else:
            raise ConfigError(f"Key '{key}' is required.")
        _check_range(value, f.metadata, key)
        values[name] = value
    return cls(**values)


def section_to_dict(obj: Any) -> dict:
    """Plain-dict view of a section (tuples become lists) for JSON and TOML round trips."""
    out = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            out[f.name] = section_to_dict(value)
        else:
            out[f.name] = _thaw(value)
    return out


def _field_default(f: dataclasses.Field) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return dataclasses.MISSING


def _plain(value: Any) -> Any:
    return section_to_dict(value) if dataclasses.is_dataclass(value) else _thaw(value)


def section_difference(recorded: dict, obj: Any, prefix: str) -> str | None:
    """The first key of section ``obj`` whose value differs from ``recorded`` (a section as
    :func:`section_to_dict` wrote it, read back from JSON), as ``"key: recorded vs now"``;
    None when they agree.

    A key that ``recorded`` lacks was added to the schema after the record was written; it
    agrees when ``obj`` holds its default, because a key is added with the default that keeps
    the behaviour from before it existed. A recorded key the schema no longer has disagrees.
    """
    names = {f.name for f in dataclasses.fields(obj)}
    for key in sorted(set(recorded) - names):
        return f"{prefix}.{key}: {recorded[key]!r} recorded, no longer a key"
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        key = f"{prefix}.{f.name}"
        if f.name not in recorded:
            default = _field_default(f)
            if default is dataclasses.MISSING or _plain(value) != _plain(default):
                return f"{key}: not recorded, {_plain(value)!r} now"
        elif dataclasses.is_dataclass(value) and isinstance(recorded[f.name], dict):
            found = section_difference(recorded[f.name], value, key)
            if found:
                return found
        elif _plain(value) != recorded[f.name]:
            return f"{key}: {recorded[f.name]!r} recorded, {_plain(value)!r} now"
    return None


def _thaw(value: Any) -> Any:
    if isinstance(value, tuple):
        return [_thaw(v) for v in value]
    return value


def describe_section(cls: type, prefix: str) -> list[dict]:
    """Rows (key, default, unit, doc, allowed) for the README key reference."""
    rows = []
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        key = f"{prefix}.{f.name}"
        if f.metadata.get("section") is not None:
            rows.extend(describe_section(f.metadata["section"], key))
            continue
        default = f.default if f.default is not MISSING else f.default_factory()
        meta = f.metadata
        allowed = ""
        if meta.get("choices"):
            allowed = ", ".join(f"`{c}`" for c in meta["choices"])
        elif meta.get("minimum") is not None or meta.get("maximum") is not None:
            lo = meta.get("minimum")
            hi = meta.get("maximum")
            op = ">" if meta.get("exclusive_minimum") else "≥"
            parts = []
            if lo is not None:
                parts.append(f"{op} {lo}")
            if hi is not None:
                parts.append(f"≤ {hi}")
            allowed = ", ".join(parts)
        rows.append(
            {
                "key": key,
                "type": _type_name(hints[f.name]),
                "default": _thaw(default),
                "unit": meta.get("unit", ""),
                "doc": meta.get("doc", ""),
                "allowed": allowed,
            }
        )
    return rows
