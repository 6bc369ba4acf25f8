"""The default signal maps of ``dbc/hil_plant.dbc``: canonical name -> ``Message.Signal``.

A plant config may give its own map in the same format (``hil_plant.bus.signal_map``); these are
what it gets when it gives none, and what the tests hold the DBC to. Besides the plant signals of
the architecture's table, both plants share the status and test-bench signals:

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
import math
from typing import Any

from hil_plant.bus.dbc import Dbc, load_dbc
from hil_plant.bus.signal_map import SignalMap
from hil_plant.errors import ConfigError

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

HST_SIGNAL_MAP: dict[str, Any] = {
    "commands": {
        "valve_current_mA": "HstValveCmd.ValveCurrent",
        "load_resistance_Nsm5": "HstLoadSetpoint.LoadResistance",
        **_BENCH_COMMANDS,
    },
    "readings": {
        "speed_rad_s": "HstFeedbackFast.Speed",
        "p_motor_in_bar": "HstFeedbackFast.PMotorIn",
        "p_motor_out_bar": "HstFeedbackFast.PMotorOut",
        # The shaft turns without end: the angle is sent modulo one revolution.
        "angle_rad": {"signal": "HstFeedbackSlow.ShaftAngle", "wrap_period": 2.0 * math.pi},
        "spool_pos_mA": "HstFeedbackSlow.SpoolPos",
        "p_pump_bar": "HstFeedbackSlow.PPump",
        "flow_in_lpm": "HstFlows.FlowIn",
        "flow_out_lpm": "HstFlows.FlowOut",
        "torque_load_Nm": "HstFlows.TorqueLoad",
        **_STATUS_READINGS,
    },
    "setpoints": {
        "speed_setpoint_rad_s": "HstSetpoint.SpeedSetpoint",
    },
}

CYLINDER_SIGNAL_MAP: dict[str, Any] = {
    "commands": {
        "valve_cmd_pct": "CylValveCmd.SpoolCmd",
        "load_mass_kg": "CylLoadSetpoint.LoadMass",
        "load_force_N": "CylLoadSetpoint.LoadForce",
        **_BENCH_COMMANDS,
    },
    "readings": {
        "position_mm": "CylFeedbackFast.Position",
        "p_a_bar": "CylFeedbackFast.PA",
        "p_b_bar": "CylFeedbackFast.PB",
        "velocity_mm_s": "CylFeedbackSlow.Velocity",
        "spool_pos_pct": "CylFeedbackSlow.SpoolPos",
        "p_supply_bar": "CylFeedbackSlow.PSupply",
        **_STATUS_READINGS,
    },
    "setpoints": {
        "position_setpoint_mm": "CylSetpoint.PositionSetpoint",
    },
}

DEFAULT_SIGNAL_MAPS: dict[str, dict[str, Any]] = {
    "hst": HST_SIGNAL_MAP,
    "cylinder": CYLINDER_SIGNAL_MAP,
}


def default_signal_map_config(plant: str) -> dict[str, Any]:
    """A fresh copy of ``plant``'s default map config (safe to edit)."""
    if plant not in DEFAULT_SIGNAL_MAPS:
        known = ", ".join(DEFAULT_SIGNAL_MAPS)
        raise ConfigError("plant", f"no default signal map for {plant!r} (known: {known})")
    return copy.deepcopy(DEFAULT_SIGNAL_MAPS[plant])


def default_signal_map(plant: str, dbc: Dbc | None = None) -> SignalMap:
    """``plant``'s default map, validated against ``dbc`` (default: ``dbc/hil_plant.dbc``)."""
    return SignalMap.from_config(
        default_signal_map_config(plant), dbc if dbc is not None else load_dbc(), where="bus"
    )
