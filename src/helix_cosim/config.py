"""One way to build the configuration dataclasses from dicts (TOML tables, FMU parameters).

Every config class (``FlowConfig`` and its parts, ``Grid``, ``WakeGridSpec``,
``ActuatorParameters``, ``ControllerConfig``) is built by :func:`from_dict`: an unknown key
is refused with a ValueError naming the key, the table it was found in and the allowed keys;
a missing required field is named with its unit and description. Fields carry their unit and
description as ``dataclasses.field`` metadata (:func:`described`), which is also where the
FMU adapters take the unit and description of the parameters that mirror config fields
(:func:`field_docs`), so a parameter is described once.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import Any, TypeVar

T = TypeVar("T")

#: metadata keys of a described field
UNIT, DESCRIPTION = "unit", "description"


def described(default: Any = dataclasses.MISSING, *, unit: str, description: str,
              **kwargs: Any) -> Any:
    """A dataclass field with its SI ``unit`` ("1": dimensionless) and ``description``."""
    return dataclasses.field(default=default, metadata={UNIT: unit, DESCRIPTION: description},
                             **kwargs)


def field_docs(cls: type) -> dict[str, tuple[str, str]]:
    """(unit, description) of every described field of ``cls``, in declaration order."""
    return {f.name: (f.metadata[UNIT], f.metadata[DESCRIPTION])
            for f in dataclasses.fields(cls) if UNIT in f.metadata}


def unknown_key_message(where: str, key: str, allowed: list[str] | tuple[str, ...],
                        qualifier: str = "", hint: str = "") -> str:
    """The one wording of an unknown key: ``unknown <where> key 'k'; allowed keys: a, b``."""
    return (f"unknown {where} key {key!r}{qualifier}; allowed keys: "
            f"{', '.join(allowed)}{hint}")


def check_keys(cls: type, data: Any, where: str, *,
               keys: tuple[str, ...] | None = None, qualifier: str = "",
               hint: str = "") -> dict[str, Any]:
    """Check ``data`` against the fields of the dataclass ``cls``; a copy of it as a dict.

    Args:
        cls: a dataclass.
        data: the mapping (a TOML table, a dict of FMU parameter values).
        where: the table's name in messages ("flow config", "grid", "turbine", ...).
        keys: the accepted keys (default: every init field of ``cls``).
        qualifier, hint: text after the key and after the allowed keys in the message.

    Raises:
        ValueError: ``data`` is not a mapping, has an unknown key, or lacks a required field.
    """
    if not isinstance(data, Mapping):
        raise ValueError(f"{where} must be a dict (table), got {type(data).__name__}")
    init_fields = [f for f in dataclasses.fields(cls) if f.init]
    allowed = keys if keys is not None else tuple(f.name for f in init_fields)
    for key in data:
        if key not in allowed:
            raise ValueError(unknown_key_message(where, key, allowed, qualifier, hint))
    for f in init_fields:
        required = (f.default is dataclasses.MISSING
                    and f.default_factory is dataclasses.MISSING)
        if required and f.name not in data:
            doc = (f" ({f.metadata[DESCRIPTION]}, {f.metadata[UNIT]})"
                   if UNIT in f.metadata else "")
            raise ValueError(f"{where} needs key {f.name!r}{doc}")
    return dict(data)


def from_dict(cls: type[T], data: Any, where: str, *,
              keys: tuple[str, ...] | None = None, qualifier: str = "", hint: str = "",
              convert: Mapping[str, Callable[[Any], Any]] | None = None) -> T:
    """``cls(**data)`` after :func:`check_keys`; ``convert``: per key, a function applied to
    its value first (a nested dict to its dataclass, a number to float), raising ValueError
    for a bad value."""
    values = check_keys(cls, data, where, keys=keys, qualifier=qualifier, hint=hint)
    for key, fn in (convert or {}).items():
        if key in values:
            values[key] = fn(values[key])
    return cls(**values)
