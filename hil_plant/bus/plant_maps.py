"""The default signal maps of the rigs: canonical name -> ``Message.Signal``.

A plant config may give its own map in the same format (``hil_plant.bus.signal_map``); the rig's
declaration (``Rig.signal_map``) is what it gets when it gives none, and what the tests hold the
DBC to. Besides a rig's own signals, every rig shares the status and test-bench signals, which its
DBC must carry (``dbc/hil_plant.dbc`` does, for every shipped rig):

=====================  ==============================  ==========================================
canonical name         DBC signal                      meaning
=====================  ==============================  ==========================================
``plant_state``        ``PlantStatus.State``           0 Init, 1 Running, 2 Paused, 3 Safe, 4 Fault
``rx_timeout``         ``PlantStatus.RxTimeout``       1 while a command message is overdue
``overrun_count``      ``PlantStatus.OverrunCount``    loop deadlines missed (saturates)
``active_faults``      ``PlantStatus.ActiveFaults``    bit n set: fault id n active
``bench_command``      ``PlantControl.Command``        0 none, 1 run, 2 pause, 3 reset
``fault_id``           ``FaultTrigger.FaultId``        fault library index
``fault_on``           ``FaultTrigger.FaultOn``        1 on, 0 off
``fault_value``        ``FaultTrigger.FaultValue``     fault magnitude (unit of the fault)
=====================  ==============================  ==========================================
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

from hil_plant.bus.dbc import Dbc, default_dbc_path, load_dbc
from hil_plant.bus.signal_map import SignalMap
from hil_plant.errors import ConfigError
from hil_plant.rigs import get_rig, rig_names

PLANT_STATE_INIT = 0
PLANT_STATE_RUNNING = 1
PLANT_STATE_PAUSED = 2
PLANT_STATE_SAFE = 3
PLANT_STATE_FAULT = 4

BENCH_COMMAND_NONE = 0
BENCH_COMMAND_RUN = 1
BENCH_COMMAND_PAUSE = 2
BENCH_COMMAND_RESET = 3

_STATUS_READINGS: dict[str, Any] = {
    "plant_state": "PlantStatus.State",
    "rx_timeout": "PlantStatus.RxTimeout",
    "overrun_count": "PlantStatus.OverrunCount",
    "active_faults": "PlantStatus.ActiveFaults",
}

_BENCH_COMMANDS: dict[str, Any] = {
    "bench_command": "PlantControl.Command",
    "fault_id": "FaultTrigger.FaultId",
    "fault_on": "FaultTrigger.FaultOn",
    "fault_value": "FaultTrigger.FaultValue",
}


def default_signal_map_config(plant: str) -> dict[str, Any]:
    """A fresh copy of rig ``plant``'s default map config (safe to edit): the rig's own signals
    (``Rig.signal_map``) plus the status and test-bench signals every rig's DBC carries."""
    rig = get_rig(plant)
    if not rig.signal_map:
        raise ConfigError("plant", f"rig {plant!r} declares no DBC signal map: it cannot run on a bus")
    config = copy.deepcopy(dict(rig.signal_map))
    for role, shared in (("commands", _BENCH_COMMANDS), ("readings", _STATUS_READINGS)):
        own = config.get(role, {})
        # the rig's own signals first (the order of the messages it sends and supervises)
        config[role] = {**own, **{name: value for name, value in shared.items() if name not in own}}
    return config


def _dbc_file(path: str | Path | None) -> Path:
    return (Path(path) if path is not None else default_dbc_path()).resolve()


def default_signal_map_configs(dbc_path: str | Path | None = None) -> dict[str, dict[str, Any]]:
    """rig name -> its default map config, for every rig framed by the DBC file at ``dbc_path``
    (None: the shipped ``dbc/hil_plant.dbc``) that declares a map."""
    wanted = _dbc_file(dbc_path)
    return {
        name: default_signal_map_config(name)
        for name in rig_names()
        if get_rig(name).signal_map and _dbc_file(get_rig(name).dbc) == wanted
    }


def rig_dbc(plant: str) -> Dbc:
    """The DBC of rig ``plant``: its own (``Rig.dbc``), else the shipped ``dbc/hil_plant.dbc``."""
    return load_dbc(get_rig(plant).dbc)


def default_signal_map(plant: str, dbc: Dbc | None = None) -> SignalMap:
    """``plant``'s default map, validated against ``dbc`` (default: the rig's DBC)."""
    return SignalMap.from_config(
        default_signal_map_config(plant), dbc if dbc is not None else rig_dbc(plant), where="bus"
    )
