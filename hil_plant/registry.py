"""A table of named declarations that other packages extend through an entry-point group.

As python-can's ``can.interfaces`` reads the group ``can.interface``: hil_plant's own rows map a name
to a module and an attribute as strings (imported only when asked for), and each installed
distribution's entry points of the group add rows. A package cannot take a shipped name: the
shipped row is kept and the package's is reported as shadowed. ``hil_plant.rigs`` (group
``hil_plant.rigs``) and ``hil_plant.effects`` (group ``hil_plant.effects``) read their tables through
:func:`read_entry_points`.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from importlib import metadata
from typing import Generic, TypeVar

from hil_plant.errors import ConfigError

__all__ = ["Entry", "Registry", "read_entry_points"]

T = TypeVar("T")


@dataclass(frozen=True)
class Entry:
    """Where a declaration is: its module and attribute, and the distribution it comes from."""

    name: str
    module: str
    attribute: str
    origin: str  # "hil_plant", or the distribution that registered it
    shadowed_by: str | None = None  # set when a shipped row of the same name wins


def read_entry_points(
    group: str, shipped: Mapping[str, tuple[str, str]], default_attribute: str
) -> tuple[dict[str, Entry], list[Entry]]:
    """(the rows found: the shipped ones in their order, then the registered ones by name; the
    registered ones a shipped row shadows). ``module:attribute`` without an attribute names
    ``default_attribute``."""
    found = {name: Entry(name, module, attr, "hil_plant") for name, (module, attr) in shipped.items()}
    registered: dict[str, Entry] = {}
    shadowed: list[Entry] = []
    for point in metadata.entry_points(group=group):
        module, _, attribute = point.value.partition(":")
        dist = point.dist.name if point.dist is not None else "unknown distribution"
        entry = Entry(point.name, module.strip(), attribute.strip() or default_attribute, dist)
        if point.name in found:
            shadowed.append(replace(entry, shadowed_by=found[point.name].origin))
            continue
        registered[point.name] = entry
    found.update(sorted(registered.items()))
    return found, shadowed


class Registry(Generic[T]):
    """One table of declarations of type ``kind`` (a ``Rig``, an ``Effect``): the rows found once
    (:func:`read_entry_points`), each declaration imported on first use, checked and kept.

    ``noun`` names a declaration in errors (``rig hst: ...``); ``name_of`` reads the name a
    declaration gives itself and ``name_word`` says what it is (``name``, ``id``), which must be
    the one it is registered under; ``adapt`` may amend a loaded declaration with its row (a
    rig's origin) before it is kept.
    """

    def __init__(
        self,
        group: str,
        shipped: Mapping[str, tuple[str, str]],
        default_attribute: str,
        kind: type[T],
        noun: str,
        name_of: Callable[[T], str],
        name_word: str,
        adapt: Callable[[T, Entry], T] | None = None,
    ) -> None:
        self.group = group
        self.shipped = shipped
        self.default_attribute = default_attribute
        self.kind = kind
        self.noun = noun
        self.name_of = name_of
        self.name_word = name_word
        self.adapt = adapt
        self._entries: dict[str, Entry] | None = None
        self._shadowed: list[Entry] = []
        self._loaded: dict[str, T] = {}

    def entries(self) -> dict[str, Entry]:
        """The rows found: the shipped ones in their order, then the registered ones by name."""
        if self._entries is None:
            self._entries, self._shadowed = read_entry_points(
                self.group, self.shipped, self.default_attribute
            )
        return self._entries

    def shadowed(self) -> list[Entry]:
        """The registered rows a shipped row of the same name shadows."""
        self.entries()
        return list(self._shadowed)

    def refresh(self) -> None:
        """Forget what was found and loaded: the next call looks at the entry points again (after a
        package was installed into the running interpreter's environment)."""
        self._entries = None
        self._shadowed = []
        self._loaded.clear()

    def load(self, name: str, entry: Entry) -> T:
        """The declaration of row ``entry`` (registered under ``name``), imported and checked once;
        a ConfigError says what failed."""
        if name in self._loaded:
            return self._loaded[name]
        where = f"{self.noun} {name}"
        source = f"{entry.module}:{entry.attribute}"
        try:
            found = getattr(importlib.import_module(entry.module), entry.attribute)
        except (ImportError, AttributeError) as err:
            raise ConfigError(where, f"{source} (from {entry.origin}) cannot be loaded: {err}") from None
        if not isinstance(found, self.kind):
            kind = f"{self.kind.__module__}.{self.kind.__qualname__}"
            raise ConfigError(where, f"{source} is a {type(found).__name__}, not a {kind}")
        if self.name_of(found) != name:
            raise ConfigError(where, f"{source} declares the {self.name_word} {self.name_of(found)!r}")
        if self.adapt is not None:
            found = self.adapt(found, entry)
        self._loaded[name] = found
        return found
