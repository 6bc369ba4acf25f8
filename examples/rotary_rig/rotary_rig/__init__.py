"""Rig ``rotary``: a servo-valve driving a vane rotary actuator against a torsion spring, a rig of
hil_plant's from a package of its own.

Installed (``pip install examples/rotary_rig``), it registers itself through the entry point
``[project.entry-points."hil_plant.rigs"] rotary = "rotary_rig:RIG"`` and every hil_plant command
finds it: ``hil-plant rigs``, ``simulate rotary``, ``run rotary``, ``accept`` of a plan whose
``config`` is ``rotary``, ``diagnose rotary``. The equations and parameters are in
``rotary_rig.equations``; this module declares every other fact hil_plant needs to know
(``hil_plant.rigs.spec.Rig``); the files it names (config, DBC) lie beside it.
"""

from __future__ import annotations

from pathlib import Path

from hil_plant.rigs.spec import (
    ControlLoopSpec,
    DiagnosisSpec,
    NominalParam,
    PidGains,
    RegimeSpec,
    Rig,
    StatusField,
)
from rotary_rig.equations import ROTARY

__all__ = ["RIG"]

HERE = Path(__file__).resolve().parent

# canonical name -> Message.Signal of rotary_rig.dbc; hil_plant adds the status and bench signals
# (PlantStatus, PlantControl, FaultTrigger), which the DBC carries
SIGNAL_MAP = {
    "commands": {
        "valve_cmd_pct": "RotValveCmd.SpoolCmd",
    },
    "readings": {
        "angle_deg": "RotFeedbackFast.Angle",
        "p_a_bar": "RotFeedbackFast.PA",
        "p_b_bar": "RotFeedbackFast.PB",
        "speed_deg_s": "RotFeedbackSlow.Speed",
        "spool_pos_pct": "RotFeedbackSlow.SpoolPos",
    },
    "setpoints": {
        "angle_setpoint_deg": "RotSetpoint.AngleSetpoint",
    },
}

RIG = Rig(
    name="rotary",
    summary="servo-valve -> vane rotary actuator -> torsion spring, 100 bar supply (examples/rotary_rig)",
    model=ROTARY,
    config=str(HERE / "rotary_spring.yaml"),
    signal_map=SIGNAL_MAP,
    dbc=str(HERE / "rotary_rig.dbc"),
    # A PI on the angle: the valve must stay a little open to feed the vane's leakage while the
    # spring is held, which a P alone leaves as a steady angle error growing with the spring's
    # torque.
    reference_loop=ControlLoopSpec(
        plant="rotary",
        command_name="valve_cmd_pct",
        measurement_name="angle_deg",
        setpoint_name="angle_setpoint_deg",
        default_setpoint=20.0,
        gains=PidGains(kp=3.0, ki=4.0, output_min=-100.0, output_max=100.0, tracking_s=0.05),
    ),
    status_fields=(
        StatusField("angle_deg", "a", "deg"),
        StatusField("valve_cmd_pct", "u", "%"),
        StatusField("p_a_bar", "pA", "bar"),
    ),
    substeps=2,
    effects="rotary_rig.effects",
    fault_targets={
        "leakage": ("cross_leak_m3_s_Pa", "valve_null_leak_m3_s_Pa"),
        "supply_drop": ("supply_Pa",),
        "air_in_oil": ("bulk_modulus_Pa",),
        "friction": ("coulomb_Nm", "viscous_Nms_rad"),
        "load_change": ("inertia_kgm2", "spring_Nm_rad"),
        "slow_spool": ("valve_tau_s",),
    },
    diagnosis=DiagnosisSpec(
        library="rotary_rig.gap:library",
        required_inputs=("valve_cmd_pct",),
        nominal=(
            NominalParam("valve_flow_m3_s_sqrtPa", "m^3/(s sqrt(Pa))", 0.7, 1.4),
            NominalParam("spring_Nm_rad", "N m/rad", 0.9, 1.1),
            NominalParam("coulomb_Nm", "N m", 0.5, 2.0),
        ),
        regimes=RegimeSpec(
            speed_signal="speed_deg_s",
            position_signal="angle_deg",
            command_inputs=("valve_cmd_pct",),
            settle_s=0.1,
            saturation=(("valve_cmd_pct", -99.5, 99.5),),
        ),
    ),
)
