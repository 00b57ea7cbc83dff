"""Typed configuration files: a YAML mapping (or a mapping already read) to a frozen dataclass.

    config = load_config("configs/refine.yaml", RefineConfig)

The dataclass is the schema: its fields' annotations say what each key holds. Nested dataclasses
come from nested mappings, tuples from lists, ``float`` fields take integers, ``Path`` fields take
strings, ``Literal`` fields take one of their values, ``X | None`` takes null. An unknown key, a
value of the wrong type or a value the dataclass itself refuses (its ``__post_init__``) is a
`graspopt.cli.UserError` naming the file and the key (``program.max_iterations``), never a
traceback. Fields not given keep their defaults; in a nested mapping, the defaults of the
enclosing field (``program: {max_iterations: 40}`` changes one key of `SynthesisConfig`'s own
default program, not of a bare `ProgramConfig()`).
"""

from __future__ import annotations

import dataclasses
import types
import typing
from pathlib import Path
from typing import Any, Mapping, TypeVar

from graspopt.cli import UserError, read_config

T = TypeVar("T")


def load_config(source: str | Path | Mapping[str, Any], cls: type[T], where: str | None = None) -> T:
    """A ``cls`` instance from a YAML file or a mapping.

    Args:
        source: a YAML file path (read with `graspopt.cli.read_config`) or a mapping of its keys.
        cls: a dataclass type (frozen or not) whose fields name the allowed keys.
        where: how errors name the source; defaults to the file path, or "config" for a mapping.

    Raises:
        UserError: the file is missing or not a mapping, or a key is unknown or ill-typed.
    """
    if isinstance(source, (str, Path)):
        where = where or str(source)
        values = read_config(source)
    else:
        values = source
    return _dataclass(cls, values, where or "config", "")


def _field_default(field: dataclasses.Field):
    """A field's default value, or None if it has none."""
    if field.default is not dataclasses.MISSING:
        return field.default
    if field.default_factory is not dataclasses.MISSING:
        return field.default_factory()
    return None


def _dataclass(cls, values, where: str, prefix: str, base=None):
    """``cls`` from a mapping; keys not given come from ``base`` (a ``cls`` instance) if set."""
    if isinstance(values, cls):
        return values
    if not isinstance(values, Mapping):
        raise UserError(f"{where}: {prefix.rstrip('.') or 'the file'}: expected a mapping of "
                        f"{cls.__name__} keys, got {values!r}")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(values) - set(fields))
    if unknown:
        raise UserError(f"{where}: unknown keys {[prefix + str(k) for k in unknown]}; known: {sorted(fields)}")
    hints = typing.get_type_hints(cls)
    kwargs = {}
    for key, value in values.items():
        default = _field_default(fields[key])
        if dataclasses.is_dataclass(hints[key]) and isinstance(default, hints[key]):
            kwargs[key] = _dataclass(hints[key], value, where, prefix + key + ".", default)
        else:
            kwargs[key] = _value(hints[key], value, where, prefix + key)
    try:
        return dataclasses.replace(base, **kwargs) if base is not None else cls(**kwargs)
    except (ValueError, TypeError) as error:
        raise UserError(f"{where}: {prefix.rstrip('.') + ': ' if prefix else ''}{error}") from None


def _value(kind, value, where: str, key: str):
    """``value`` as the annotation ``kind`` wants it, or UserError naming ``key``."""
    origin, args = typing.get_origin(kind), typing.get_args(kind)
    if kind is Any or kind is object:
        return value
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for option in (a for a in args if a is not type(None)):
            try:
                return _value(option, value, where, key)
            except UserError as error:
                errors.append(error)
        raise UserError(f"{where}: {key}: expected {_name(kind)}, got {value!r}")
    if origin is typing.Literal:
        if value in args and not isinstance(value, bool):
            return value
        raise UserError(f"{where}: {key}: {value!r} is not one of {', '.join(map(str, args))}")
    if dataclasses.is_dataclass(kind):
        return _dataclass(kind, value, where, key + ".")
    if origin is tuple or kind is tuple:
        if not isinstance(value, (list, tuple)):
            raise UserError(f"{where}: {key}: expected a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_value(args[0], item, where, f"{key}[{i}]") for i, item in enumerate(value))
        if args and len(args) != len(value):
            raise UserError(f"{where}: {key}: expected {len(args)} items, got {len(value)}")
        return tuple(_value(a, item, where, f"{key}[{i}]") if args else item
                     for i, (a, item) in enumerate(zip(args or [Any] * len(value), value)))
    if origin is list or kind is list:
        if not isinstance(value, (list, tuple)):
            raise UserError(f"{where}: {key}: expected a list, got {value!r}")
        return [_value(args[0], item, where, f"{key}[{i}]") if args else item for i, item in enumerate(value)]
    if origin is dict or kind is dict:
        if not isinstance(value, Mapping):
            raise UserError(f"{where}: {key}: expected a mapping, got {value!r}")
        if not args:
            return dict(value)
        return {_value(args[0], k, where, f"{key} key"): _value(args[1], v, where, f"{key}.{k}") for k, v in value.items()}
    if kind is bool:
        if isinstance(value, bool):
            return value
    elif kind is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif kind is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
    elif kind is str:
        if isinstance(value, str):
            return value
    elif kind is Path:
        if isinstance(value, (str, Path)):
            return Path(value)
    elif isinstance(kind, type) and isinstance(value, kind):
        return value
    raise UserError(f"{where}: {key}: expected {_name(kind)}, got {value!r}")


def _name(kind) -> str:
    """A reader's name for an annotation: ``float``, ``str or None``, ``list of str``."""
    origin, args = typing.get_origin(kind), typing.get_args(kind)
    if origin in (typing.Union, types.UnionType):
        return " or ".join("None" if a is type(None) else _name(a) for a in args)
    if origin in (tuple, list):
        return f"a list of {_name(args[0])}" if args else "a list"
    if origin is dict:
        return "a mapping"
    if dataclasses.is_dataclass(kind):
        return f"a mapping of {kind.__name__} keys"
    return getattr(kind, "__name__", str(kind))
