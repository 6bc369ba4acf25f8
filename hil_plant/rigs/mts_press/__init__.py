"""Rig ``mts_press``: an MTS uniaxial servo-hydraulic press in closed-loop displacement control,
pushing an MR damper (the rig of ``data/mts_mr_damper``).

The equations and parameters are in ``hil_plant.rigs.mts_press.equations``; this module declares
every other fact hil_plant knows about the rig (``hil_plant.rigs.spec.Rig``).
"""

from __future__ import annotations

from hil_plant.rigs.mts_press.equations import MTS_PRESS
from hil_plant.rigs.spec import DiagnosisSpec, NominalParam, RegimeSpec, Rig, StatusField

__all__ = ["RIG"]

RIG = Rig(
    name="mts_press",
    summary="MTS press in displacement control pushing an MR damper (closed loop, Bouc-Wen load)",
    model=MTS_PRESS,
    config="mts_press_mr_damper.yaml",
    signal_map={},
    status_fields=(
        StatusField("position_mm", "position", "mm"),
        StatusField("position_cmd_mm", "position_cmd", "mm"),
        StatusField("force_N", "force", "N", 1),
    ),
    # a linear 3-state loop: one ROS34PW2 step per millisecond is exact enough
    substeps=1,
    fault_targets={
        "friction": ("damping_Ns_m",),
    },
    diagnosis=DiagnosisSpec(
        library="hil_plant.gap.plants:press_library",
        required_inputs=("position_cmd_mm",),
        nominal=(
            NominalParam("loop_gain_1_s", "1/s", 0.7, 1.4),
            NominalParam("loop_lag_s", "s", 0.5, 2.0),
            NominalParam("position_offset_mm", "mm", abs_low=-1.0, abs_high=1.0),
            NominalParam("damping_Ns_m", "N s/m", 0.05, 20.0),
            # the damper's gas spring and preload drift little with the coil current; its
            # viscous coefficient may change many times over (it is what the coil current sets)
            NominalParam("stiffness_N_m", "N/m", 0.5, 2.0),
            NominalParam("preload_N", "N", abs_low=-1.0e3, abs_high=1.0e3),
        ),
        regimes=RegimeSpec(
            speed_signal=None,
            position_signal="position_mm",
            command_inputs=("position_cmd_mm",),
            settle_s=0.1,
        ),
    ),
)
