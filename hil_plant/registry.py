"""A table of named declarations that other packages extend through an entry-point group.

As python-can's ``can.interfaces`` reads the group ``can.interface``: hil_plant's own rows map a name
to a module and an attribute as strings (imported only when asked for), and each installed
distribution's entry points of the group add rows. A package cannot take a shipped name: the
shipped row is kept and the package's is reported as shadowed. ``hil_plant.rigs`` (group
``hil_plant.rigs``) and ``hil_plant.effects`` (group ``hil_plant.effects``) read their tables through
:func:`read_entry_points`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from importlib import metadata

__all__ = ["Entry", "read_entry_points"]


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
