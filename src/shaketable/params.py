"""Frozen, validated parameter objects and their strict loading from mappings (TOML).

Every component's configuration is a frozen dataclass whose ``__post_init__`` validates it with
the helpers here. :func:`from_mapping` builds one from a (possibly nested) mapping and rejects
unknown keys, so that a typo in a configuration file is an error rather than silently ignored.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from shaketable.errors import ConfigError

T = TypeVar("T")


def _show(value: Any) -> str:
    """A value for a message: numbers plainly (``nan``, ``0.5``; never ``np.float64(nan)``)."""
    if isinstance(value, int | float | np.number) and not isinstance(value, bool):
        return f"{float(value):g}" if isinstance(value, float | np.floating) else str(value)
    return repr(value)


def require_finite(name: str, value: float) -> None:
    if (not isinstance(value, int | float | np.number) or isinstance(value, bool)
            or not math.isfinite(value)):
        raise ConfigError(f"{name} = {_show(value)}: expected a finite number; fix the value")


def require_positive(name: str, value: float) -> None:
    require_finite(name, value)
    if value <= 0:
        raise ConfigError(f"{name} = {_show(value)}: expected a value > 0; fix the value")


def require_nonnegative(name: str, value: float) -> None:
    require_finite(name, value)
    if value < 0:
        raise ConfigError(f"{name} = {_show(value)}: expected a value >= 0; fix the value")


def require_range(name: str, value: float, lo: float, hi: float) -> None:
    require_finite(name, value)
    if not lo <= value <= hi:
        raise ConfigError(f"{name} = {_show(value)}: expected a value in [{lo:g}, {hi:g}]; fix "
                          "the value")


# Seeds are stored in the results (an HDF5 int64 attribute): NumPy takes any integer >= 0.
SEED_MAX = 2**63 - 1


def require_seed(name: str, value: int) -> None:
    """A seed NumPy and HDF5 both accept: a whole number in [0, 2**63 - 1]."""
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= SEED_MAX:
        raise ConfigError(f"{name} {value}: expected a whole number from 0 to 2**63 - 1 "
                          f"({SEED_MAX}); give e.g. {name} 0")


def _is_dataclass_type(tp: Any) -> bool:
    return isinstance(tp, type) and dataclasses.is_dataclass(tp)


def from_mapping(cls: type[T], data: Mapping[str, Any], where: str = "") -> T:
    """Build dataclass ``cls`` from ``data``; nested dataclass fields take nested mappings.

    Unknown keys raise :class:`ConfigError` naming the key, the section and the valid keys.
    Missing keys take the dataclass defaults.
    """
    if not isinstance(data, Mapping):
        raise ConfigError(
            f"[{where}] = {data!r}: expected a table of keys; fix the file" if where else
            f"the configuration is {data!r}: expected a table of keys; fix the file"
        )
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        # The user knows the sections and keys of a TOML file, not our classes.
        if not where:
            raise ConfigError(
                f"unknown configuration section [{unknown[0]}]; valid sections: "
                f"{', '.join(sorted(fields))}"
            )
        raise ConfigError(
            f"unknown configuration key {unknown[0]!r} in [{where}]; valid keys: "
            f"{', '.join(sorted(fields))}"
        )
    kwargs: dict[str, Any] = {}
    for name, value in data.items():
        tp = hints[name]
        sub = f"{where}.{name}" if where else name
        if _is_dataclass_type(tp):
            kwargs[name] = from_mapping(tp, value, sub)
        else:
            kwargs[name] = _coerce(tp, value, sub)
    return cls(**kwargs)


def _coerce(tp: Any, value: Any, where: str) -> Any:
    origin = typing.get_origin(tp)
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{where} = {value!r}: expected a number; fix the value")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where} = {value!r}: expected an integer; fix the value")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where} = {value!r}: expected true or false; fix the value")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where} = {value!r}: expected a string; fix the value")
        return value
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{where} = {value!r}: expected a list; fix the value")
        args = typing.get_args(tp)
        inner = args[0] if args else float
        return tuple(_coerce(inner, v, where) for v in value)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if value is None:
            return None
        return _coerce(args[0], value, where)
    return value


def to_mapping(obj: Any) -> dict[str, Any]:
    """A dataclass as a plain nested dict (for writing the configuration used by a run)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if dataclasses.is_dataclass(v):
            out[f.name] = to_mapping(v)
        elif isinstance(v, tuple):
            out[f.name] = list(v)
        else:
            out[f.name] = v
    return out


def read_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file, turning every failure into a one-line :class:`ConfigError`."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"configuration file {str(p)!r} not found; check the path")
    try:
        with p.open("rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(
            f"configuration file {str(p)!r} is not valid TOML ({exc}); fix the file"
        ) from None
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"configuration file {str(p)!r} is not UTF-8 text (byte 0x{exc.object[exc.start]:02x} "
            f"at offset {exc.start}): expected a TOML file; check the path"
        ) from None
    except OSError as exc:
        raise ConfigError(
            f"configuration file {str(p)!r} cannot be read ({exc.strerror or exc}); check the "
            "path and its permissions"
        ) from None


def merge(base: Mapping[str, Any], override: Mapping[str, Any]) -> dict[str, Any]:
    """Deep-merge ``override`` into ``base`` (override wins); both left unchanged."""
    out = dict(base)
    for k, v in override.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = merge(out[k], v)
        else:
            out[k] = v
    return out
