"""Command-line overrides and JSON for the frozen config dataclasses (one per component).

Every subcommand that runs a config takes ``--config FILE`` (YAML, nested mappings for nested
configs) and ``--set key=value``, the one way to change a config field from the command line;
nested configs use dots (``--set operator.forward_mps=0.15``). Values are read as YAML scalars
and checked against the field's type, so a typo fails loudly; enum-like fields are typed
``Literal`` and :func:`check_choices` refuses any other value.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import types
import typing
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Literal, TypeVar

ConfigT = TypeVar("ConfigT")


class ConfigError(ValueError):
    """A config file, ``--set`` or field value that does not fit the config; the CLI prints it
    as a usage error."""


def _float_or_keep(text: str) -> float | str:
    try:
        return float(text)
    except ValueError:
        return text


def _optional_path(hint: Any) -> bool:
    """Whether a field annotated ``hint`` is ``Path | None``."""
    is_union = typing.get_origin(hint) in (typing.Union, types.UnionType)
    return is_union and Path in typing.get_args(hint)


def _coerce(name: str, value: Any, current: Any, hint: Any = None) -> Any:
    """Make a YAML value fit the field's current type, or say why it cannot."""
    if current is None and isinstance(value, str) and _optional_path(hint):
        return Path(value)
    if isinstance(current, tuple) and isinstance(value, list):
        value = tuple(value)
    elif isinstance(current, float) and type(value) is int:
        value = float(value)
    elif isinstance(current, float) and isinstance(value, str):
        value = _float_or_keep(value)  # YAML 1.1 reads "1e-3" (no dot) as a string
    elif isinstance(current, Path) and isinstance(value, str):
        value = Path(value)
    mismatch = not isinstance(value, type(current)) or isinstance(value, bool) != isinstance(
        current, bool
    )
    if current is not None and mismatch:
        raise ConfigError(
            f"--set {name}: expected {type(current).__name__}, got {value!r} "
            f"({type(value).__name__})"
        )
    return value


def _apply(config: Any, path: list[str], raw: str, full_name: str) -> Any:
    names = {field.name for field in dataclasses.fields(config)}
    head = path[0]
    if head not in names:
        raise ConfigError(
            f"--set {full_name}: {type(config).__name__} has no field {head!r}; "
            f"fields: {', '.join(sorted(names))}"
        )
    current = getattr(config, head)
    if len(path) > 1:
        if not dataclasses.is_dataclass(current):
            raise ConfigError(f"--set {full_name}: {head!r} is not a nested config")
        return _replace(config, head, _apply(current, path[1:], raw, full_name), full_name)
    import yaml  # lazily: the edge runtime imports this module and installs no PyYAML

    hint = typing.get_type_hints(type(config)).get(head)
    value = _coerce(full_name, yaml.safe_load(raw), current, hint)
    return _replace(config, head, value, full_name)


def _replace(config: Any, name: str, value: Any, full_name: str) -> Any:
    """``config`` with one field changed; its own checks' errors name the ``--set``."""
    try:
        return dataclasses.replace(config, **{name: value})
    except ConfigError:
        raise
    except ValueError as error:
        raise ConfigError(f"--set {full_name}={value!r}: {error}") from error


def override(config: ConfigT, assignments: Sequence[str]) -> ConfigT:
    """A copy of ``config`` with each ``key=value`` assignment applied, in order."""
    for assignment in assignments:
        key, separator, raw = assignment.partition("=")
        if not separator or not key:
            raise ConfigError(f"--set expects key=value, got {assignment!r}")
        config = _apply(config, key.split("."), raw, key)
    return config


def check_choices(config: Any) -> None:
    """Refuse a value outside its ``Literal`` type in any field of ``config`` (call it from
    ``__post_init__``): the error names the config, the field and the choices."""
    for name, hint in typing.get_type_hints(type(config)).items():
        if typing.get_origin(hint) is Literal and getattr(config, name) not in (
            choices := typing.get_args(hint)
        ):
            raise ConfigError(
                f"{type(config).__name__}.{name} must be one of {', '.join(map(str, choices))}, "
                f"not {getattr(config, name)!r}"
            )


def to_json(value: Any) -> Any:
    """``value`` as plain JSON values, configs nested anywhere in it included: dataclasses
    become mappings, paths strings and tuples lists. Two configs are the same when their
    ``to_json`` are equal, which is how runs decide whether an earlier result can be reused."""

    def encode(item: Any) -> Any:
        if dataclasses.is_dataclass(item) and not isinstance(item, type):
            return dataclasses.asdict(item)
        return str(item)

    return json.loads(json.dumps(value, default=encode))


def _flatten(mapping: dict[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    items: list[tuple[str, Any]] = []
    for key, value in mapping.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            items += _flatten(value, f"{name}.")
        else:
            items.append((name, value))
    return items


def from_mapping(config: ConfigT, mapping: Mapping[str, Any]) -> ConfigT:
    """``config`` updated from a mapping of fields (nested mappings for nested configs), with
    the same typed checks as ``--set``, so a misspelt key fails."""
    import yaml

    return override(
        config,
        [
            f"{key}={yaml.safe_dump(value, default_flow_style=True).strip()}"
            for key, value in _flatten(dict(mapping))
        ],
    )


def load_config(config: ConfigT, path: Path | None, assignments: Sequence[str] = ()) -> ConfigT:
    """``config`` updated from a YAML file (nested mappings for nested configs), then ``--set``.

    The file goes through the same typed checks as ``--set``, so a misspelt key fails.
    """
    import yaml

    if path is not None:
        loaded = yaml.safe_load(Path(path).read_text()) or {}
        if not isinstance(loaded, dict):
            raise ConfigError(f"{path}: expected a mapping of config fields at the top level")
        config = from_mapping(config, loaded)
    return override(config, assignments)


def add_config_arguments(parser: argparse.ArgumentParser, config_name: str) -> None:
    """``--config FILE`` and ``--set KEY=VALUE`` for the fields of the config class named
    ``config_name`` (a name, so that building the parser imports no backend); read them back
    with ``load_config(Config(), args.config, args.set)``. A misspelt key lists the fields."""
    parser.add_argument(
        "--config", type=Path, default=None, help=f"YAML file of {config_name} fields"
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help=f"override a field of {config_name} (after --config; repeatable; dots for nested)",
    )
