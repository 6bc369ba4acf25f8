"""The registry of rigs: rig name -> its declaration (``hil_plant.rigs.spec.Rig``), imported lazily.

As python-can's ``can.interfaces`` does for buses, a table maps each shipped rig to a module and an
attribute as strings, and other packages add their rigs through the entry-point group
``hil_plant.rigs``. A user's package declares, in its ``pyproject.toml``::

    [project.entry-points."hil_plant.rigs"]
    rotary = "my_rig:RIG"          # a hil_plant.rigs.spec.Rig

and after ``pip install`` its rig is found by every command (``hil-plant rigs`` lists it) with no
edit inside hil_plant. A shipped rig's name cannot be taken by a package: the shipped one is kept
and ``hil-plant rigs`` reports the other as shadowed. ``examples/rotary_rig`` is a complete example.

=============  ===========================================================================
rig            what
=============  ===========================================================================
``hst``        servo-valve -> axial piston motor -> loading pump (Dasgupta, Watton, Pan 2006)
``cylinder``   FESTO TP511: MOOG DDV633 valve -> differential cylinder (Hancu et al. 2005)
``mts_press``  servo-hydraulic press in position control with an MR damper specimen
=============  ===========================================================================
"""

from __future__ import annotations

import importlib
from dataclasses import replace

from hil_plant.errors import ConfigError
from hil_plant.registry import Entry, read_entry_points
from hil_plant.rigs.spec import Rig

__all__ = ["ENTRY_POINT_GROUP", "RIGS", "RigEntry", "get_rig", "refresh", "rig_entries", "rig_names"]

ENTRY_POINT_GROUP = "hil_plant.rigs"

#: The shipped rigs: name -> (module, attribute).
RIGS: dict[str, tuple[str, str]] = {
    "hst": ("hil_plant.rigs.hst", "RIG"),
    "cylinder": ("hil_plant.rigs.cylinder", "RIG"),
    "mts_press": ("hil_plant.rigs.mts_press", "RIG"),
}


#: Where a rig is declared: its module and attribute, and the distribution it comes from
RigEntry = Entry


_entries: dict[str, RigEntry] | None = None
_shadowed: list[RigEntry] = []
_loaded: dict[str, Rig] = {}


def _discover() -> dict[str, RigEntry]:
    global _entries
    if _entries is None:
        _entries, shadowed = read_entry_points(ENTRY_POINT_GROUP, RIGS, "RIG")
        _shadowed[:] = shadowed
    return _entries


def refresh() -> None:
    """Forget what was found and loaded: the next call looks at the entry points again (after a
    package was installed into the running interpreter's environment)."""
    global _entries
    _entries = None
    _shadowed.clear()
    _loaded.clear()


def rig_entries() -> tuple[list[RigEntry], list[RigEntry]]:
    """(the rigs found, in name order; the entry points shadowed by a rig of the same name)."""
    found = _discover()
    return [found[name] for name in sorted(found)], list(_shadowed)


def rig_names() -> tuple[str, ...]:
    """The names of every rig found (shipped and registered), sorted."""
    return tuple(sorted(_discover()))


def get_rig(name: str) -> Rig:
    """The rig registered under ``name``; a ConfigError names the known rigs or what failed."""
    if name in _loaded:
        return _loaded[name]
    found = _discover()
    entry = found.get(name)
    if entry is None:
        raise ConfigError("plant", f"unknown rig {name!r}; known: {', '.join(sorted(found))}")
    try:
        rig = getattr(importlib.import_module(entry.module), entry.attribute)
    except (ImportError, AttributeError) as err:
        raise ConfigError(
            f"rig {name}", f"{entry.module}:{entry.attribute} (from {entry.origin}) cannot be loaded: {err}"
        ) from None
    if not isinstance(rig, Rig):
        raise ConfigError(
            f"rig {name}",
            f"{entry.module}:{entry.attribute} is a {type(rig).__name__}, not a hil_plant.rigs.spec.Rig",
        )
    if rig.name != name:
        raise ConfigError(f"rig {name}", f"{entry.module}:{entry.attribute} declares the name {rig.name!r}")
    if rig.origin != entry.origin:
        rig = replace(rig, origin=entry.origin)
    _loaded[name] = rig
    return rig
