"""The fault kinds by name: a table of strings, imported lazily (python-can's ``BACKENDS`` habit).

Only the modules of the kinds a script uses are imported, so a kind that cannot load breaks only
the scripts that use it. A new kind is one class (``hil_plant.faults.base.FaultKind``) and one line
here.
"""

from __future__ import annotations

import importlib

from hil_plant.faults.base import FaultKind

__all__ = ["FAMILIES", "KINDS", "get_kind", "kinds_by_family"]

#: kind name -> (module, class)
KINDS: dict[str, tuple[str, str]] = {
    # sensors: on readings, before encoding
    "bias": ("hil_plant.faults.sensors", "Bias"),
    "gain": ("hil_plant.faults.sensors", "Gain"),
    "drift": ("hil_plant.faults.sensors", "Drift"),
    "noise": ("hil_plant.faults.sensors", "Noise"),
    "stuck": ("hil_plant.faults.sensors", "Stuck"),
    "dropout": ("hil_plant.faults.sensors", "Dropout"),
    "quantisation": ("hil_plant.faults.sensors", "Quantisation"),
    "out_of_range": ("hil_plant.faults.sensors", "OutOfRange"),
    # actuator: on commands, before the step
    "valve_stuck": ("hil_plant.faults.actuator", "ValveStuck"),
    "gain_loss": ("hil_plant.faults.actuator", "GainLoss"),
    "dead_band": ("hil_plant.faults.actuator", "DeadBand"),
    "slow_spool": ("hil_plant.faults.actuator", "SlowSpool"),
    "drive_noise": ("hil_plant.faults.actuator", "DriveNoise"),
    # plant: parameters changed at run time
    "leakage": ("hil_plant.faults.plant", "Leakage"),
    "effect": ("hil_plant.faults.plant", "EffectFault"),
    "supply_drop": ("hil_plant.faults.plant", "SupplyDrop"),
    "air_in_oil": ("hil_plant.faults.plant", "AirInOil"),
    "friction": ("hil_plant.faults.plant", "Friction"),
    "load_change": ("hil_plant.faults.plant", "LoadChange"),
    "relief_drift": ("hil_plant.faults.plant", "ReliefDrift"),
    "param": ("hil_plant.faults.plant", "ParamChange"),
    # bus: on received and sent frames
    "drop": ("hil_plant.faults.bus", "DropFrames"),
    "silent": ("hil_plant.faults.bus", "Silent"),
    "delay": ("hil_plant.faults.bus", "DelayFrames"),
    "reorder": ("hil_plant.faults.bus", "ReorderFrames"),
    "corrupt": ("hil_plant.faults.bus", "CorruptBits"),
    "counter_freeze": ("hil_plant.faults.bus", "CounterFreeze"),
    "counter_jump": ("hil_plant.faults.bus", "CounterJump"),
    "wrong_checksum": ("hil_plant.faults.bus", "WrongChecksum"),
    "dlc": ("hil_plant.faults.bus", "ChangeDlc"),
    "babble": ("hil_plant.faults.bus", "Babble"),
}

#: module -> family name, for listings
FAMILIES: dict[str, str] = {
    "hil_plant.faults.sensors": "sensor",
    "hil_plant.faults.actuator": "actuator",
    "hil_plant.faults.plant": "plant",
    "hil_plant.faults.bus": "bus",
}


def kinds_by_family() -> dict[str, list[str]]:
    """Kind names grouped by family, in table order."""
    grouped: dict[str, list[str]] = {}
    for name, (module, _) in KINDS.items():
        grouped.setdefault(FAMILIES[module], []).append(name)
    return grouped


def get_kind(name: str) -> type[FaultKind]:
    """The class of kind ``name``; ``KeyError`` for an unknown name."""
    module_name, class_name = KINDS[name]
    kind = getattr(importlib.import_module(module_name), class_name)
    if not (isinstance(kind, type) and issubclass(kind, FaultKind)):
        raise TypeError(f"{module_name}.{class_name} is not a FaultKind")
    return kind
