"""The registry of physical effects: effect id -> the module that is the effect, imported lazily.

An effect is one module (its contract: ``hil_plant.effects.spec``): its physics, its forms at the
sites of a rig's equations (templates, ``hil_plant.models.compose``), ``EFFECT = Effect(id=...,
description=..., roles=...)``, and a keyword-only ``attach(*, ...)`` that a rig calls with its own
states, units and ranges (``hil_plant.rigs.hst.effects``). As python-can's ``can.interfaces`` does
for buses and ``hil_plant.rigs`` for rigs, a table maps each shipped effect to its module and
attribute as strings, and other packages add theirs through the entry-point group
``hil_plant.effects``; their ``pyproject.toml`` declares::

    [project.entry-points."hil_plant.effects"]
    vane_leakage = "my_rig.vane_leakage:EFFECT"      # a hil_plant.effects.spec.Effect

A shipped effect's id cannot be taken by a package: the shipped one is kept and the other reported
as shadowed. The ids, descriptions and readings effects of the gap library
(``hil_plant.gap.effects``) are derived from this table, in its order (shipped first, in the order
below, which the diagnosis's ranking keeps; then the registered ones by id).

=========================  ==================================  ============================
effect id (module)         sites                               factory
=========================  ==================================  ============================
``valve_dead_band``        valve_opening                       ``attach``
``friction_stiction``      friction_excess, effect_states      ``attach``, ``attach_seal``
``load_valve_nonlinear``   load_flow                           ``attach``
``piston_ripple``          displacement                        ``attach``
``bulk_modulus``           port_stiffness                      ``attach``
``line_dynamics``          valve_port_pressures, port_flows    ``attach``
``valve_dynamics``         spool_dynamics | spool_lag,         ``attach_second_order``,
                           spool_rate                          ``attach_first_order``
``sensor_delay``           (the readings)                      ``parameters``
``sensor_bias_gain``       (the readings)                      ``parameters``
``supply_pressure_droop``  supply_pressure, effect_states |     ``attach``, ``attach_pumped``
                           pump_flow, supply_stiffness
``leakage_change``         leakage | leakage_conductances      ``attach``,
                                                               ``attach_conductances``
``drive_current_noise``    drive_command                       ``attach``
``load_friction``          load_reaction, effect_states        ``attach``
``cross_port_relief``      port_relief                         ``attach`` (a rig element)
=========================  ==================================  ============================
"""

from __future__ import annotations

import importlib
import types

from hil_plant.effects.spec import Effect
from hil_plant.errors import ConfigError
from hil_plant.registry import Entry, Registry

__all__ = [
    "EFFECTS",
    "ENTRY_POINT_GROUP",
    "EffectEntry",
    "effect_entries",
    "effect_ids",
    "effect_module",
    "get_effect",
    "refresh",
    "shipped_ids",
]

ENTRY_POINT_GROUP = "hil_plant.effects"

#: The shipped effects: id -> (module, attribute), in the gap library's order.
EFFECTS: dict[str, tuple[str, str]] = {
    effect_id: (f"hil_plant.effects.{effect_id}", "EFFECT")
    for effect_id in (
        "valve_dead_band",
        "friction_stiction",
        "load_valve_nonlinear",
        "piston_ripple",
        "bulk_modulus",
        "line_dynamics",
        "valve_dynamics",
        "sensor_delay",
        "sensor_bias_gain",
        "supply_pressure_droop",
        "leakage_change",
        "drive_current_noise",
        "load_friction",
        "cross_port_relief",
    )
}


#: Where an effect is declared (``name`` its id): module, attribute, the distribution it comes from
EffectEntry = Entry

_REGISTRY: Registry[Effect] = Registry(
    ENTRY_POINT_GROUP, EFFECTS, "EFFECT", Effect, "effect", lambda effect: effect.id, "id"
)


def refresh() -> None:
    """Forget what was found and loaded: the next call looks at the entry points again (after a
    package was installed into the running interpreter's environment)."""
    _REGISTRY.refresh()


def effect_entries() -> tuple[list[Entry], list[Entry]]:
    """(the effects found, shipped first in the table's order, then the registered ones by id; the
    entry points shadowed by a shipped effect of the same id)."""
    return list(_REGISTRY.entries().values()), _REGISTRY.shadowed()


def effect_ids() -> tuple[str, ...]:
    """The ids of every effect found, in the order of :func:`effect_entries`."""
    return tuple(_REGISTRY.entries())


def shipped_ids() -> tuple[str, ...]:
    """The ids of hil_plant's own effects, in the table's order (those the benchmark's truth
    simulator carries)."""
    return tuple(EFFECTS)


def get_effect(effect_id: str) -> Effect:
    """The effect registered under ``effect_id``; a ConfigError names the known ids or what failed."""
    found = _REGISTRY.entries()
    entry = found.get(effect_id)
    if entry is None:
        raise ConfigError("effect", f"unknown effect {effect_id!r}; known: {', '.join(found)}")
    return _REGISTRY.load(effect_id, entry)


def effect_module(effect_id: str) -> types.ModuleType:
    """The module that is the effect ``effect_id`` (its forms, factories and physics)."""
    get_effect(effect_id)
    return importlib.import_module(_REGISTRY.entries()[effect_id].module)
