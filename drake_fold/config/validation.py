"""Typed YAML loading with errors that name the offending key.

Config dataclasses declare limits with :func:`spec`; :func:`load_typed` checks the raw YAML
against the schema (unknown keys, wrong types), loads it with pydrake's ``yaml_load_typed``
and then checks every value (finite numbers, ranges, choices). Every error is a
:class:`ConfigError` whose message starts with the dotted key, e.g.
``fabric.areal_density: must be > 0, got -1.0``.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml

from drake_fold.config.errors import ConfigError  # noqa: F401 (re-exported)

T = TypeVar("T")


def spec(
    default: Any = dataclasses.MISSING,
    *,
    factory: Any = dataclasses.MISSING,
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
    choices: tuple | None = None,
    inf_ok: bool = False,
    doc: str = "",
) -> Any:
    """A dataclass field with validation metadata.

    Args:
        default: default value (scalars).
        factory: default factory (lists, nested dataclasses).
        lo, hi: inclusive bounds for numbers (each element for lists of numbers).
        lo_open: if True the lower bound is strict (value > lo).
        choices: allowed values.
        inf_ok: +inf is a meaningful value (e.g. "no limit", "Gaussian"); NaN and −inf are not.
        doc: one line with units, shown in errors and docs.
    """
    meta = {"lo": lo, "hi": hi, "lo_open": lo_open, "choices": choices, "inf_ok": inf_ok,
            "doc": doc}
    if factory is not dataclasses.MISSING:
        return dataclasses.field(default_factory=factory, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def _origin_args(tp: Any) -> tuple[Any, tuple]:
    return typing.get_origin(tp), typing.get_args(tp)


def _check_raw(schema: Any, raw: Any, key: str) -> None:
    """Check unknown keys and primitive types in raw YAML data against a dataclass schema (or
    a Drake config struct: a class with ``__fields__``)."""
    if dataclasses.is_dataclass(schema) or hasattr(schema, "__fields__"):
        if raw is None:
            return
        if not isinstance(raw, dict):
            raise ConfigError(f"{key or '<top>'}: expected a mapping, got {type(raw).__name__}")
        if dataclasses.is_dataclass(schema):
            hints = typing.get_type_hints(schema)
            names = {f.name for f in dataclasses.fields(schema)}
        else:
            hints = {f.name: f.type for f in schema.__fields__}
            names = set(hints)
        moved = getattr(schema, "MOVED_KEYS", {})
        for k, v in raw.items():
            sub = f"{key}.{k}" if key else str(k)
            if k in moved and k not in names:
                raise ConfigError(f"{sub}: moved to {moved[k]}")
            if k not in names:
                raise ConfigError(f"{sub}: unknown key (allowed: {', '.join(sorted(names))})")
            _check_raw(hints[k], v, sub)
        return
    origin, args = _origin_args(schema)
    if origin in (typing.Union, types.UnionType):
        if raw is None and type(None) in args:
            return
        errors = []
        for a in args:
            if a is type(None):
                continue
            try:
                _check_raw(a, raw, key)
                return
            except ConfigError as e:
                errors.append(str(e))
        raise ConfigError(errors[0] if errors else f"{key}: bad value {raw!r}")
    if origin is list:
        if not isinstance(raw, list):
            raise ConfigError(f"{key}: expected a list, got {raw!r}")
        for i, v in enumerate(raw):
            _check_raw(args[0], v, f"{key}[{i}]")
        return
    if origin is dict:
        if not isinstance(raw, dict):
            raise ConfigError(f"{key}: expected a mapping, got {raw!r}")
        for k, v in raw.items():
            _check_raw(args[1], v, f"{key}.{k}")
        return
    if schema is float:
        if isinstance(raw, bool) or not isinstance(raw, int | float):
            raise ConfigError(f"{key}: expected a number, got {raw!r}")
    elif schema is int:
        if isinstance(raw, bool) or not isinstance(raw, int):
            raise ConfigError(f"{key}: expected an integer, got {raw!r}")
    elif schema is bool:
        if not isinstance(raw, bool):
            raise ConfigError(f"{key}: expected true or false, got {raw!r}")
    elif schema is str and not isinstance(raw, str):
        raise ConfigError(f"{key}: expected a string, got {raw!r}")


def _check_number(v: Any, meta: dict, key: str) -> None:
    if isinstance(v, bool) or not isinstance(v, int | float):
        return
    if meta.get("inf_ok") and v == math.inf:
        return
    if not math.isfinite(v):
        raise ConfigError(f"{key}: must be finite, got {v!r}")
    lo, hi = meta.get("lo"), meta.get("hi")
    if lo is not None:
        if meta.get("lo_open") and not v > lo:
            raise ConfigError(f"{key}: must be > {lo}, got {v!r}")
        if not meta.get("lo_open") and not v >= lo:
            raise ConfigError(f"{key}: must be >= {lo}, got {v!r}")
    if hi is not None and not v <= hi:
        raise ConfigError(f"{key}: must be <= {hi}, got {v!r}")


def validate(obj: Any, key: str = "") -> None:
    """Check every field of a (nested) config dataclass against its :func:`spec` metadata.

    Raises:
        ConfigError: naming the first offending key.
    """
    if not dataclasses.is_dataclass(obj):
        return
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        sub = f"{key}.{f.name}" if key else f.name
        meta = dict(f.metadata)
        if meta.get("choices") is not None and v not in meta["choices"]:
            raise ConfigError(f"{sub}: must be one of {list(meta['choices'])}, got {v!r}")
        if isinstance(v, list):
            for i, e in enumerate(v):
                _check_number(e, meta, f"{sub}[{i}]")
                validate(e, f"{sub}[{i}]")
        else:
            _check_number(v, meta, sub)
            validate(v, sub)
    check = getattr(obj, "check", None)
    if callable(check):
        try:
            check()
        except ConfigError as e:
            raise ConfigError(f"{key}.{e}" if key else str(e)) from None


def load_typed(schema: type[T], *, path: str | Path | None = None, text: str | None = None,
               defaults: T | None = None) -> T:
    """Load and validate a config dataclass from a YAML file or string.

    Args:
        schema: the dataclass type.
        path: YAML file (mutually exclusive with ``text``).
        text: YAML text.
        defaults: values for keys the YAML leaves out (default: the schema's defaults).

    Raises:
        ConfigError: unknown key, wrong type, or bad value, naming the key.
    """
    if (path is None) == (text is None):
        raise ValueError("give exactly one of path or text")
    if path is not None:
        p = Path(path)
        if not p.is_file():
            raise ConfigError(f"config file not found: {p}")
        try:
            text = p.read_text()
        except UnicodeDecodeError:
            raise ConfigError(f"{p}: not a text (UTF-8 YAML) file") from None
        except OSError as e:
            raise ConfigError(f"{p}: cannot read ({e.strerror})") from None
        if not text.strip():
            raise ConfigError(f"{p}: empty file (expected YAML keys)")
    try:
        raw = yaml.safe_load(text) or {}
    except yaml.YAMLError as e:
        raise ConfigError(f"<yaml>: not valid YAML: {e}") from None
    _check_raw(schema, raw, "")
    from pydrake.common.yaml import yaml_load_typed

    try:
        # A mapping in the YAML (e.g. a Scenario's model_drivers) replaces the default one.
        if defaults is not None:
            obj = yaml_load_typed(data=text, defaults=defaults, retain_map_defaults=False)
        else:
            obj = yaml_load_typed(schema=schema, data=text, retain_map_defaults=False)
    except (RuntimeError, ValueError, TypeError) as e:
        raise ConfigError(f"<yaml>: {e}") from None
    validate(obj)
    return obj
