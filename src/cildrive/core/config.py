"""The typed config loader: YAML (or a mapping) into frozen dataclasses, with overrides.

Every config of cildrive (training, simulator, expert, runtime, evaluation, collection)
is a frozen, keyword-only dataclass whose ``__post_init__`` validates. :func:`load_typed`
reads one from a shipped name, a YAML path or a mapping, applies ``--set``-style
overrides (``KEY=VALUE``, the key dotted through sections, the value read as YAML), and
turns every unknown key, wrong type or bad value into one
:class:`~cildrive.core.errors.ConfigError` naming the file and the key.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import os
import types
import typing
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

import yaml

from cildrive.core.errors import ConfigError
from cildrive.core.io import to_jsonable

T = TypeVar("T")

SHIPPED_CONFIG_DIR = Path(__file__).resolve().parent.parent / "configs"  # package data


def check(cond: bool, key: str, reason: str) -> None:
    """Raise ``ConfigError("key: reason")`` unless ``cond``: for ``__post_init__``."""
    if not cond:
        raise ConfigError(f"{key}: {reason}")


def to_plain(value: Any) -> Any:
    """A config as plain YAML/JSON values (enums as their strings, tuples as lists)."""
    return to_jsonable(value)


def shipped_configs(folder: Path = SHIPPED_CONFIG_DIR) -> list[str]:
    """The names of the configs that ship with cildrive in ``folder``."""
    return sorted(p.stem for p in folder.glob("*.yaml"))


def read_yaml_mapping(path: str | os.PathLike[str]) -> dict[str, Any]:
    """A YAML file whose top level is a mapping (empty file: ``{}``), or ConfigError."""
    file = str(path)
    try:
        raw = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(f"{file}: cannot read: {exc.strerror or exc}") from None
    except yaml.YAMLError as exc:
        # PyYAML's text spans several lines (context, a source excerpt, a caret): one line
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        what = " ".join(str(getattr(exc, "problem", None) or exc).split())
        context = getattr(exc, "context", None)
        if context:
            what = f"{what} ({' '.join(str(context).split())})"
        raise ConfigError(f"{file}: not valid YAML{where}: {what[:200]}") from None
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        raise ConfigError(f"{file}: the top level must be a mapping")
    return raw


def load_typed(cls: type[T], source: str | os.PathLike[str] | Mapping[str, Any] | None,
               overrides: Sequence[str] = (), *, shipped: Path | None = None,
               option: str = "--config", defaults: T | None = None) -> T:
    """A validated ``cls`` from a shipped name, a YAML path, a mapping or None (defaults).

    A bare name without a suffix that is not an existing file is looked up as
    ``shipped/NAME.yaml``. ``overrides`` are ``KEY=VALUE`` strings applied on top. With
    ``defaults`` (an instance), the file's values go over it section by section, so a
    file that sets one key of a nested section keeps that section's other defaults.
    """
    if source is None:
        raw: dict[str, Any] = {}
        file = "--set" if overrides else "<defaults>"
    elif isinstance(source, Mapping):
        raw, file = dict(source), "<config>"
    else:
        path = Path(source)
        if shipped is not None and not path.suffix and not path.exists():
            path = shipped / f"{source}.yaml"
            if not path.exists():
                raise ConfigError(f"{option}: no config named {str(source)!r}; shipped: "
                                  f"{', '.join(shipped_configs(shipped))}, or give a YAML path")
        file = str(path)
        raw = read_yaml_mapping(path)
    if defaults is not None:
        raw = merge(to_plain(defaults), raw)
    for item in overrides:
        apply_override(raw, item)
    try:
        return build(cls, raw, "")
    except ConfigError as exc:
        raise ConfigError(f"{file}: {exc}") from None


def merge(base: dict[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with ``over``'s values on top, mappings merged key by key (copies)."""
    out = dict(base)
    for key, value in over.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], value)
        else:
            out[key] = value
    return out


def apply_override(raw: dict[str, Any], item: str) -> None:
    """Set ``raw[a][b] = VALUE`` for ``item = "a.b=VALUE"`` (VALUE read as YAML)."""
    key, sep, text = item.partition("=")
    if not sep or not key:
        raise ConfigError(f"--set {item!r}: expected KEY=VALUE, e.g. optim.lr=3e-4")
    try:
        value = yaml.safe_load(text) if text else None
    except yaml.YAMLError:
        value = text
    node = raw
    parts = key.split(".")
    for part in parts[:-1]:
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise ConfigError(f"--set {item!r}: {part} is not a section")
    node[parts[-1]] = value


def build(cls: type[T], raw: Any, prefix: str = "") -> T:
    """``cls(**raw)`` with every value coerced to its field's type; ConfigError otherwise."""
    where = prefix.rstrip(".") or "config"
    if not isinstance(raw, Mapping):
        raise ConfigError(f"{where}: must be a mapping, got {type(raw).__name__}")
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(raw) - names)
    if unknown:
        raise ConfigError(f"{prefix}{unknown[0]}: unknown key; {where} takes "
                          f"{', '.join(sorted(names))}")
    values = {name: _coerce(hints[name], raw[name], f"{prefix}{name}") for name in raw}
    try:
        return cls(**values)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: {exc}") from None


def _coerce(hint: Any, value: Any, key: str) -> Any:
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        if isinstance(value, hint):  # already built
            return value
        return build(hint, value, f"{key}.")
    args = typing.get_args(hint)
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        return _coerce(next(a for a in args if a is not type(None)), value, key)
    if typing.get_origin(hint) is tuple:
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{key}: must be a list, got {value!r}")
        inner = args[0] if args else Any
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(inner, v, f"{key}[{i}]") for i, v in enumerate(value))
        if args and len(args) != len(value):
            raise ConfigError(f"{key}: must have {len(args)} items, got {len(value)}")
        return tuple(_coerce(a, v, f"{key}[{i}]") for i, (a, v) in
                     enumerate(zip(args or [Any] * len(value), value, strict=True)))
    if isinstance(hint, type) and issubclass(hint, enum.Enum):
        try:
            return hint(value)
        except ValueError:
            raise ConfigError(f"{key}: must be one of {[m.value for m in hint]}, got "
                              f"{value!r}") from None
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{key}: must be true or false, got {value!r}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{key}: must be an integer, got {value!r}")
        return value
    if hint is float:
        if isinstance(value, str):  # YAML reads 1e-5 (no dot) as a string
            try:
                value = float(value)
            except ValueError:
                pass
        if isinstance(value, bool) or not isinstance(value, int | float) \
                or not math.isfinite(value):
            raise ConfigError(f"{key}: must be a finite number, got {value!r}")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f"{key}: must be a string, got {value!r}")
        return value
    return value
