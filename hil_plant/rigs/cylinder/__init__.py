"""Rig ``cylinder``: the FESTO TP511 rig, a MOOG DDV633 valve driving a differential cylinder
(Hancu, Maties, Balan 2005).

The equations and parameters are in ``hil_plant.rigs.cylinder.equations``; this module declares
every other fact hil_plant knows about the rig (``hil_plant.rigs.spec.Rig``).
"""

from __future__ import annotations

from hil_plant.rigs.cylinder.equations import CYLINDER
from hil_plant.rigs.spec import (
    ControlLoopSpec,
    DiagnosisSpec,
    NominalParam,
    PidGains,
    RegimeSpec,
    Reproduction,
    Rig,
    StatusField,
)

__all__ = ["RIG"]

SIGNAL_MAP = {
    "commands": {
        "valve_cmd_pct": "CylValveCmd.SpoolCmd",
        "load_mass_kg": "CylLoadSetpoint.LoadMass",
        "load_force_N": "CylLoadSetpoint.LoadForce",
    },
    "readings": {
        "position_mm": "CylFeedbackFast.Position",
        "p_a_bar": "CylFeedbackFast.PA",
        "p_b_bar": "CylFeedbackFast.PB",
        "velocity_mm_s": "CylFeedbackSlow.Velocity",
        "spool_pos_pct": "CylFeedbackSlow.SpoolPos",
        "p_supply_bar": "CylFeedbackSlow.PSupply",
    },
    "setpoints": {
        "position_setpoint_mm": "CylSetpoint.PositionSetpoint",
    },
}

RIG = Rig(
    name="cylinder",
    summary="FESTO TP511: MOOG DDV633 valve -> differential cylinder, 3.8 l/min pump, 60 bar relief",
    model=CYLINDER,
    config="cylinder_festo_tp511.yaml",
    signal_map=SIGNAL_MAP,
    # The plant starts at mid-stroke (100 mm): the default setpoint is a 20 mm extension step.
    reference_loop=ControlLoopSpec(
        plant="cylinder",
        command_name="valve_cmd_pct",
        measurement_name="position_mm",
        setpoint_name="position_setpoint_mm",
        default_setpoint=120.0,
        gains=PidGains(
            kp=5.0,
            ki=2.0,
            kd=0.05,
            output_min=-100.0,
            output_max=100.0,
            derivative_filter_s=2.0e-3,
            tracking_s=0.05,
        ),
    ),
    status_fields=(
        StatusField("position_mm", "position", "mm"),
        StatusField("valve_cmd_pct", "valve", "%"),
        StatusField("p_a_bar", "p_a", "bar", 1),
        StatusField("p_b_bar", "p_b", "bar", 1),
    ),
    substeps=3,
    fault_targets={
        "leakage": ("K1_m3_s_Pa", "valve_null_leak_m3_s_Pa"),
        "supply_drop": ("pump_flow_m3_s", "relief_crack_Pa"),
        "air_in_oil": ("bulk_modulus_Pa",),
        "friction": ("coulomb_N", "viscous_Ns_m"),
        "relief_drift": ("relief_crack_Pa",),
        # the bench's commanded load mass (an input), changed before the step
        "load_change": ("load_mass_kg",),
        "slow_spool": ("valve_tau_s",),
    },
    effects="hil_plant.rigs.cylinder.effects",
    diagnosis=DiagnosisSpec(
        library="hil_plant.rigs.cylinder.gap:library",
        required_inputs=("valve_cmd_pct",),
        nominal=(
            NominalParam("valve_rated_flow_m3_s", "m^3/s", 0.7, 1.4),
            NominalParam("coulomb_N", "N", 0.5, 2.0),
            NominalParam("viscous_Ns_m", "N s/m", 0.5, 2.0),
            NominalParam("relief_crack_Pa", "Pa", 0.9, 1.1),
            # the oil's stiffness in the chambers (its hoses, the air it holds, its temperature) is
            # known to a few percent at best, and that shows in the rod-side pressure
            NominalParam("bulk_modulus_Pa", "Pa", 0.8, 1.25),
            # a bore and rod within their tolerances: the areas' ratio sets the chamber pressures
            # in steady motion, so a fraction of a percent off shows in the bore-side pressure
            NominalParam("A1_m2", "m^2", 0.98, 1.02),
            NominalParam("A2_m2", "m^2", 0.98, 1.02),
        ),
        regimes=RegimeSpec(
            speed_signal="velocity_mm_s",
            position_signal="position_mm",
            command_inputs=("valve_cmd_pct", "load_mass_kg", "load_force_N", "position_setpoint_mm"),
            settle_s=0.2,
            saturation=(("valve_cmd_pct", -99.5, 99.5), ("position_mm", 0.5, 199.5)),
        ),
    ),
    bench_scenarios=("cylinder_rectangular.yaml", "cylinder_chirp.yaml"),
    # pre-roll: long against the cylinder's slowest settling (about 0.2 s at 50 kg)
    reproduce=Reproduction(
        studies="hil_plant.reproduce.hancu", paper="Hancu, Maties, Balan (2005)", preroll_s=0.5
    ),
)
