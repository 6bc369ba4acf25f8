"""Strict reading of YAML files at the boundary: every error names the file and the key path.

The YAML loader rejects duplicate keys (a silent overwrite in a config is a lost setting) and the
helpers below check types, finiteness and known keys, raising ``ConfigError("<file>", "<path>: <what>")``;
an unknown key gets the closest known one (``hil_plant.suggest``).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import yaml

from hil_plant.errors import ConfigError
from hil_plant.suggest import closest, hint


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader that refuses duplicate keys in a mapping."""


def _construct_mapping(loader: _StrictLoader, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
    seen: set[Any] = set()
    for key_node, _value_node in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in seen:
            raise yaml.constructor.ConstructorError(None, None, f"duplicate key {key!r}", key_node.start_mark)
        seen.add(key)
    return loader.construct_mapping(node, deep=deep)


_StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def load_yaml(path: str | Path) -> Any:
    """Parse a YAML file; a missing file or a syntax error becomes a ConfigError naming the file."""
    where = str(path)
    if not where:
        raise ConfigError("''", "an empty path names no file")
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(where, "file not found" + _sibling_hint(Path(path))) from None
    except OSError as err:
        raise ConfigError(where, f"cannot read: {err.strerror or err}") from err
    except UnicodeDecodeError as err:
        raise ConfigError(where, f"not a YAML text file (not UTF-8 at byte {err.start})") from None
    try:
        return yaml.load(text, Loader=_StrictLoader)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        at = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
        problem = getattr(err, "problem", None) or str(err)
        raise ConfigError(where, f"{at}invalid YAML: {problem}") from err


def _sibling_hint(path: Path) -> str:
    """`` (did you mean `folder/x.yaml`?)`` for the file of the same folder and kind most like a
    missing one: a misspelt plan, scenario or fault script path gets its closest, as a key does."""
    folder = path.parent
    try:
        siblings = [p.name for p in folder.iterdir() if p.suffix == path.suffix and p.is_file()]
    except OSError:
        return ""  # the folder is missing too: nothing to offer
    match = closest(path.name, siblings)
    return f" (did you mean `{folder / match}`?)" if match is not None else ""


def key_path(*parts: str | int) -> str:
    """'inputs.valve_current_mA.at_s' style path of a key."""
    return ".".join(str(p) for p in parts if p != "")


class Section:
    """A mapping read from a file, with its file and key path for error messages."""

    def __init__(self, data: Any, file: str, path: str = "") -> None:
        if data is None:
            data = {}
        if not isinstance(data, dict):
            raise ConfigError(file, f"{path or '<top level>'}: must be a mapping, got {type(data).__name__}")
        self.data: dict[str, Any] = data
        self.file = file
        self.path = path

    def error(self, key: str, what: str) -> ConfigError:
        return ConfigError(self.file, f"{key_path(self.path, key) or '<top level>'}: {what}")

    def check_keys(
        self, allowed: set[str] | frozenset[str], required: set[str] | frozenset[str] = frozenset()
    ) -> None:
        for key in self.data:
            if not isinstance(key, str):
                raise self.error(str(key), "keys must be strings")
            if key not in allowed:
                raise self.error(key, f"unknown key ({hint(key, allowed)})")
        for key in sorted(required):
            if key not in self.data:
                raise self.error(key, "missing required key")

    def section(self, key: str) -> Section:
        return Section(self.data.get(key), self.file, key_path(self.path, key))

    def number(
        self,
        key: str,
        default: float | None = None,
        low: float = -math.inf,
        high: float = math.inf,
        low_inclusive: bool = True,
    ) -> float:
        if key not in self.data:
            if default is None:
                raise self.error(key, "missing required number")
            return default
        return as_number(self.data[key], self.error, key, low, high, low_inclusive)

    def integer(self, key: str, default: int | None = None, low: int = 0, high: int = 2**31) -> int:
        if key not in self.data:
            if default is None:
                raise self.error(key, "missing required integer")
            return default
        value = self.data[key]
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(key, f"must be an integer, got {value!r}")
        if not low <= value <= high:
            raise self.error(key, f"{value} is outside [{low}, {high}]")
        return value

    def string(self, key: str, default: str | None = None, choices: tuple[str, ...] | None = None) -> str:
        if key not in self.data:
            if default is None:
                raise self.error(key, "missing required string")
            return default
        value = self.data[key]
        if not isinstance(value, str):
            raise self.error(key, f"must be a string, got {value!r}")
        if choices is not None and value not in choices:
            match = closest(value, choices)
            also = f"; did you mean `{match}`?" if match is not None else ""
            raise self.error(key, f"{value!r} is not one of {', '.join(choices)}{also}")
        return value


def as_number(
    value: Any,
    error: Any,
    key: str,
    low: float = -math.inf,
    high: float = math.inf,
    low_inclusive: bool = True,
) -> float:
    """A finite float within bounds, or ``error(key, what)`` raised."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        if isinstance(value, str):
            try:
                value = float(value)
            except ValueError:
                raise error(key, f"must be a number, got {value!r}") from None
        else:
            raise error(key, f"must be a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise error(key, f"must be finite, got {value!r}")
    too_low = number < low if low_inclusive else number <= low
    if too_low or number > high:
        bracket = "[" if low_inclusive else "("
        raise error(key, f"{number:g} is outside {bracket}{low:g}, {high:g}]")
    return number
