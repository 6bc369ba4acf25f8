"""Rig ``mts_press``: an MTS uniaxial servo-hydraulic press in closed-loop displacement control,
pushing an MR damper (the rig of ``data/mts_mr_damper``).

The equations and parameters are in ``hil_plant.rigs.mts_press.equations``; this module declares
every other fact hil_plant knows about the rig (``hil_plant.rigs.spec.Rig``).
"""

from __future__ import annotations

from hil_plant.rigs.mts_press.equations import MTS_PRESS
from hil_plant.rigs.spec import (
    ControlLoopSpec,
    DiagnosisSpec,
    NominalParam,
    PidGains,
    RegimeSpec,
    Rig,
    StatusField,
)

__all__ = ["RIG"]

SIGNAL_MAP = {
    "commands": {
        "position_cmd_mm": "MtsPositionCmd.PositionCmd",
    },
    "readings": {
        "position_mm": "MtsFeedbackFast.Position",
        "force_N": "MtsFeedbackFast.Force",
    },
    "setpoints": {
        "position_setpoint_mm": "MtsSetpoint.PositionSetpoint",
    },
}

RIG = Rig(
    name="mts_press",
    summary="MTS press in displacement control pushing an MR damper (closed loop, Bouc-Wen load)",
    model=MTS_PRESS,
    config="mts_press_mr_damper.yaml",
    effects="hil_plant.rigs.mts_press.effects",
    signal_map=SIGNAL_MAP,
    # The press closes its own displacement loop: the controller under test commands a displacement,
    # not a valve. The reference is an outer PI on the measured displacement that removes the
    # press's command offset and lag: Ki / Kp = 40 /s puts the PI's zero near the press's dominant
    # closed-loop pole (48 rad/s in the shipped config, with its loop gain K = 40 /s), so a step
    # settles much as a first-order lag: 0 -> 1 mm, 90 % in 0.052 s, within 2 % in 0.10 s, 0.04 %
    # overshoot (on the virtual bus at 1 kHz; with 4 frames of delay 2 % in 0.09 s, no overshoot).
    # The integral carries the whole command in steady state (the P part sees no error then).
    reference_loop=ControlLoopSpec(
        plant="mts_press",
        command_name="position_cmd_mm",
        measurement_name="position_mm",
        setpoint_name="position_setpoint_mm",
        default_setpoint=1.0,
        gains=PidGains(kp=1.0, ki=40.0, output_min=-25.0, output_max=25.0, tracking_s=0.05),
    ),
    status_fields=(
        StatusField("position_mm", "position", "mm"),
        StatusField("position_cmd_mm", "position_cmd", "mm"),
        StatusField("force_N", "force", "N", 1),
    ),
    # a linear 2-state loop (3 with the load's hysteresis): one ROS34PW2 step per millisecond is exact enough
    substeps=1,
    # A press in displacement control has no valve a fault can reach from outside: the faults act on
    # its loop (a lower supply pressure lowers the valve's flow gain and so the loop gain; a silted
    # pilot stage slows the valve) and on the specimen (the MR damper's viscous coefficient, which
    # its coil current sets; the gas spring and its preload). Command faults (valve_stuck, gain_loss,
    # dead_band, drive_noise) act on position_cmd_mm.
    fault_targets={
        "supply_drop": ("loop_gain_1_s",),
        "slow_spool": ("loop_lag_s",),
        "friction": ("damping_Ns_m",),
        "load_change": ("stiffness_N_m", "preload_N"),
    },
    diagnosis=DiagnosisSpec(
        library="hil_plant.rigs.mts_press.gap:library",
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
