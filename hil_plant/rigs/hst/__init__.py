"""Rig ``hst``: servo-valve -> axial piston motor -> loading pump (Dasgupta, Watton, Pan 2006).

The equations and parameters are in ``hil_plant.rigs.hst.equations``; this module declares every
other fact hil_plant knows about the rig (``hil_plant.rigs.spec.Rig``).
"""

from __future__ import annotations

import math

from hil_plant.rigs.hst.equations import HST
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
        "valve_current_mA": "HstValveCmd.ValveCurrent",
        "load_resistance_Nsm5": "HstLoadSetpoint.LoadResistance",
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
    },
    "setpoints": {
        "speed_setpoint_rad_s": "HstSetpoint.SpeedSetpoint",
    },
}

RIG = Rig(
    name="hst",
    summary="servo-valve -> axial piston motor -> loading pump through a relief valve, 100 bar supply",
    model=HST,
    config="hst_dasgupta2006.yaml",
    signal_map=SIGNAL_MAP,
    # The valve is clipped at its rated 15 mA by the model; commanding more only winds up.
    reference_loop=ControlLoopSpec(
        plant="hst",
        command_name="valve_current_mA",
        measurement_name="speed_rad_s",
        setpoint_name="speed_setpoint_rad_s",
        default_setpoint=50.0,
        gains=PidGains(kp=0.2, ki=4.0, kd=0.0, output_min=-15.0, output_max=15.0, tracking_s=0.05),
    ),
    status_fields=(
        StatusField("speed_rad_s", "speed", "rad/s"),
        StatusField("valve_current_mA", "valve", "mA"),
        StatusField("p_motor_in_bar", "p_motor_in", "bar", 1),
        StatusField("p_motor_out_bar", "p_motor_out", "bar", 1),
    ),
    substeps=2,
    fault_targets={
        "leakage": ("Ripl_Nsm5", "Rlkg_Nsm5"),
        "supply_drop": ("Psupl_Pa",),
        "air_in_oil": ("Kpm_Nm5", "Kpp_Nm5"),
        "friction": ("Tst_Nm", "Rl_Nms_rad"),
        "load_change": ("J_kgm2",),
        "relief_drift": ("load_valve_crack_Pa",),
        "dead_band": ("dead_band_mA",),
        "slow_spool": ("spool_wn_rad_s",),
    },
    effects="hil_plant.rigs.hst.effects",
    diagnosis=DiagnosisSpec(
        library="hil_plant.rigs.hst.gap:library",
        required_inputs=("valve_current_mA",),
        nominal=(
            NominalParam("kf_m3_s_per_mA_sqrtPa", "m^3/s/(mA sqrt(Pa))", 0.7, 1.4),
            NominalParam("Dm_m3_rad", "m^3/rad", 0.9, 1.1),
            # the loading pump's displacement is known no better than the motor's: left at its
            # config value, a few percent off shows in the pump pressure Rpl Dp w as a transducer gain
            NominalParam("Dp_m3_rad", "m^3/rad", 0.9, 1.1),
            NominalParam("Rl_Nms_rad", "N m s/rad", 0.5, 2.0),
            NominalParam("Tst_Nm", "N m", 0.5, 2.0),
            # the supply regulator's setting and the load's inertia are known to a few percent
            NominalParam("Psupl_Pa", "Pa", 0.9, 1.1),
            NominalParam("J_kgm2", "kg m^2", 0.8, 1.25),
        ),
        regimes=RegimeSpec(
            speed_signal="speed_rad_s",
            position_signal=None,
            command_inputs=("valve_current_mA", "load_resistance_Nsm5"),
            settle_s=0.25,
            saturation=(("valve_current_mA", -14.9, 14.9), ("p_motor_in_bar", 1.0, 97.0)),
        ),
    ),
    bench_scenarios=("hst_square_current.yaml", "hst_chirp_current.yaml"),
    reproduce=Reproduction(studies="hil_plant.reproduce.dasgupta", paper="Dasgupta, Watton, Pan (2006)"),
)
