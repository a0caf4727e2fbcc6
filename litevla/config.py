"""Command-line overrides and JSON for the frozen config dataclasses (one per component).

``--set key=value`` is the one way to change a config field from the command line; nested
configs use dots (``--set operator.forward_speed_mps=0.15``). Values are read as YAML scalars
and checked against the type of the field's current value, so a typo fails loudly.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TypeVar

import yaml

ConfigT = TypeVar("ConfigT")


def _float_or_keep(text: str) -> float | str:
    try:
        return float(text)
    except ValueError:
        return text


def _coerce(name: str, value: Any, current: Any) -> Any:
    """Make a YAML value fit the field's current type, or say why it cannot."""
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
        raise ValueError(
            f"--set {name}: expected {type(current).__name__}, got {value!r} "
            f"({type(value).__name__})"
        )
    return value


def _apply(config: Any, path: list[str], raw: str, full_name: str) -> Any:
    names = {field.name for field in dataclasses.fields(config)}
    head = path[0]
    if head not in names:
        raise ValueError(
            f"--set {full_name}: {type(config).__name__} has no field {head!r}; "
            f"fields: {', '.join(sorted(names))}"
        )
    current = getattr(config, head)
    if len(path) > 1:
        if not dataclasses.is_dataclass(current):
            raise ValueError(f"--set {full_name}: {head!r} is not a nested config")
        return dataclasses.replace(config, **{head: _apply(current, path[1:], raw, full_name)})
    value = _coerce(full_name, yaml.safe_load(raw), current)
    return dataclasses.replace(config, **{head: value})


def override(config: ConfigT, assignments: Sequence[str]) -> ConfigT:
    """A copy of ``config`` with each ``key=value`` assignment applied, in order."""
    for assignment in assignments:
        key, separator, raw = assignment.partition("=")
        if not separator or not key:
            raise ValueError(f"--set expects key=value, got {assignment!r}")
        config = _apply(config, key.split("."), raw, key)
    return config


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


def load_config(config: ConfigT, path: Path | None, assignments: Sequence[str] = ()) -> ConfigT:
    """``config`` updated from a YAML file (nested mappings for nested configs), then ``--set``.

    The file goes through the same typed checks as ``--set``, so a misspelt key fails.
    """
    if path is not None:
        loaded = yaml.safe_load(Path(path).read_text()) or {}
        if not isinstance(loaded, dict):
            raise ValueError(f"{path}: expected a mapping of config fields at the top level")
        file_assignments = [
            f"{key}={yaml.safe_dump(value, default_flow_style=True).strip()}"
            for key, value in _flatten(loaded)
        ]
        config = override(config, file_assignments)
    return override(config, assignments)
