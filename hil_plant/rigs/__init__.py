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

from dataclasses import replace

from hil_plant.errors import ConfigError
from hil_plant.registry import Entry, Registry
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


def _with_origin(rig: Rig, entry: Entry) -> Rig:
    """A rig as ``hil-plant rigs`` tells it: with the distribution that registered it."""
    return rig if rig.origin == entry.origin else replace(rig, origin=entry.origin)


_REGISTRY: Registry[Rig] = Registry(
    ENTRY_POINT_GROUP, RIGS, "RIG", Rig, "rig", lambda rig: rig.name, "name", _with_origin
)


def refresh() -> None:
    """Forget what was found and loaded: the next call looks at the entry points again (after a
    package was installed into the running interpreter's environment)."""
    _REGISTRY.refresh()


def rig_entries() -> tuple[list[RigEntry], list[RigEntry]]:
    """(the rigs found, in name order; the entry points shadowed by a rig of the same name)."""
    found = _REGISTRY.entries()
    return [found[name] for name in sorted(found)], _REGISTRY.shadowed()


def rig_names() -> tuple[str, ...]:
    """The names of every rig found (shipped and registered), sorted."""
    return tuple(sorted(_REGISTRY.entries()))


def get_rig(name: str) -> Rig:
    """The rig registered under ``name``; a ConfigError names the known rigs or what failed."""
    found = _REGISTRY.entries()
    entry = found.get(name)
    if entry is None:
        raise ConfigError("plant", f"unknown rig {name!r}; known: {', '.join(sorted(found))}")
    return _REGISTRY.load(name, entry)
