"""What a cylinder log's inputs are in the tests that build one from the model (shared by the
start tests and the log-rate tests)."""

from __future__ import annotations

import numpy as np

from hil_plant.models.base import FloatArray


def cylinder_inputs(command_pct: FloatArray, load_N: float = 0.0) -> dict[str, FloatArray]:
    """A cylinder log's inputs: ``command_pct`` on the valve, 10 kg moved against ``load_N``."""
    n = command_pct.size
    return {
        "valve_cmd_pct": command_pct,
        "load_mass_kg": np.full(n, 10.0),
        "load_force_N": np.full(n, load_N),
        "position_setpoint_mm": np.full(n, 100.0),
    }
