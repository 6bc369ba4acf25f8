"""The hst rig's gap diagnosis set-up: the rig with every effect of ``hil_plant.rigs.hst.effects``
attached, and what its logs say at a run's start (``Rig.diagnosis.library`` names ``library``).

The hst carries every plant effect of the library. Its piston ripple is phased by the logged shaft
angle where a run logs it: the ripple's reference inputs (``ref_angle_rad``, ``ref_speed_rad_s``,
``ref_time_s``, added by the effect) are fed from the run's readings and its time.
"""

from __future__ import annotations

from hil_plant.gap.plants import RUN_TIME, GapPlant, library_plant
from hil_plant.rigs.hst.effects import library as composed_library
from hil_plant.rigs.spec import DiagnosisSpec, Rig

__all__ = ["library"]


def library(rig: Rig, spec: DiagnosisSpec) -> GapPlant:
    """The hst rig's gap plant (module docstring)."""
    return library_plant(
        rig,
        spec,
        composed_library(),
        not_compared=("angle_rad",),
        # the ripple is locked to the real shaft: the model's angle drifts from it by the integral
        # of any speed error (1 % of 25 rad/s is 4 rad over a 16 s run, many periods of an
        # 18-per-revolution line), so a phase fitted on one run would not hold on another
        reading_switches=(("gap_ripple_angle_ref", "angle_rad"),),
        # the logged shaft angle and speed at the start of each frame, and the frame's start time
        reference_inputs=(
            ("ref_angle_rad", "angle_rad"),
            ("ref_speed_rad_s", "speed_rad_s"),
            ("ref_time_s", RUN_TIME),
        ),
        start_readings=(
            ("Pmi_Pa", "p_motor_in_bar"),
            ("Pmo_Pa", "p_motor_out_bar"),
            ("Ppp_Pa", "p_pump_bar"),
            ("omega_rad_s", "speed_rad_s"),
            ("angle_rad", "angle_rad"),
        ),
        # the lines' valve-side pressures and flows are left to the start's equilibrium with the
        # measured port pressures: held level with the ports, a line carries no flow (its drop
        # R q is zero), and a motor turning at the first sample would then start with its lines
        # empty of flow, a pressure spike in the first milliseconds of every run
    )
