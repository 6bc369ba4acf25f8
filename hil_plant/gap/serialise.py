"""A result dataclass as JSON, from its declaration: one function writes every result of the diagnosis.

A dataclass is written field by field (``dataclasses.fields``), in the order declared, each as the
``Json`` in its metadata (``json_field(...)``) says: under another key, with its numbers rounded to
other decimals or written as they are, inside a nested object together with the other fields of its
group, or not at all. A value that the JSON shows but the object does not hold (a name made of its
parts, a filter of a table) is a field with ``derived`` metadata, ``init=False`` and a default of
None: it is computed from the object when written.

Every other value is written by its kind: a nested dataclass the same way, a mapping as an object, a
list or tuple as an array, a string, bool or None as it is, and a number (any that is not a bool) as
a float rounded to ``Json.digits`` decimals, or null where it is not finite (JSON has no NaN).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

#: The key of a field's ``Json`` in its metadata.
JSON = "json"


@dataclass(frozen=True)
class Json:
    """How one field is written."""

    key: str | None = None  # the JSON key (None: the field's name)
    # decimals every number in the field keeps; None: written as they are (a count, an index)
    digits: int | None = 6
    omit: bool = False
    group: str | None = None  # written inside this object, beside the other fields of the group
    # keys of the mappings inside the field whose numbers are written as they are (a run's index)
    exact_keys: tuple[str, ...] = ()
    view: Callable[[Any], Any] | None = None  # the value written, from the object that holds the field


PLAIN = Json()


def json_field(**spec: Any) -> dict[str, Json]:
    """A field's metadata: ``field(metadata=json_field(key="noise_floor"))``."""
    return {JSON: Json(**spec)}


def derived(view: Callable[[Any], Any], **spec: Any) -> dict[str, Json]:
    """The metadata of a field that only the JSON holds, computed from the object by ``view`` when
    written: ``_effect: None = field(default=None, init=False, repr=False, metadata=derived(...))``."""
    return {JSON: Json(view=view, **spec)}


def to_json(value: Any, spec: Json = PLAIN) -> Any:
    """``value`` as plain JSON data (module docstring)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return _written_object(value)
    if value is None or isinstance(value, str | bool):
        return value
    if isinstance(value, numbers.Real):
        if spec.digits is None:
            return value
        return round(float(value), spec.digits) if math.isfinite(value) else None
    if isinstance(value, Mapping):
        exact = dataclasses.replace(spec, digits=None)
        return {k: to_json(v, exact if k in spec.exact_keys else spec) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [to_json(v, spec) for v in value]
    raise TypeError(f"no JSON form for a {type(value).__name__}")


def _written_object(value: Any) -> dict[str, Any]:
    written: dict[str, Any] = {}
    for f in dataclasses.fields(value):
        spec = f.metadata.get(JSON, PLAIN)
        if spec.omit:
            continue
        item = spec.view(value) if spec.view is not None else getattr(value, f.name)
        target = written if spec.group is None else written.setdefault(spec.group, {})
        target[spec.key or f.name] = to_json(item, spec)
    return written
