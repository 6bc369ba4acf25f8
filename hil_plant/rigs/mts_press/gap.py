"""The mts_press rig's gap diagnosis set-up: the press with every effect of
``hil_plant.rigs.mts_press.effects`` attached, why it cannot carry the library's others, and the
loop stiffness its force effects are fitted with (``Rig.diagnosis.library`` names ``library``).

A force beyond the linear load slows the loop only through the velocity stiffness b_h
(``hil_plant.rigs.mts_press.equations``), which the 0 A calibration cannot pin down: the two force
effects fit it with their own parameters.
"""

from __future__ import annotations

from hil_plant.gap.effects import FitParam
from hil_plant.gap.plants import GapPlant, library_plant
from hil_plant.rigs.mts_press.effects import library as composed_library
from hil_plant.rigs.spec import DiagnosisSpec, Rig

__all__ = ["library"]

#: b_h, fitted with each force effect: a force the loop was not calibrated with is the only thing
#: that reveals it
VELOCITY_STIFFNESS = FitParam(
    "velocity_stiffness_Ns_m", "N s/m", 1.0e6, 1.0e3, 1.0e10, start=1.0e7, log=True, magnitude=False
)


def library(rig: Rig, spec: DiagnosisSpec) -> GapPlant:
    """The press's gap plant (module docstring)."""
    return library_plant(
        rig,
        spec,
        composed_library(),
        coupled_params={
            "load_friction": (VELOCITY_STIFFNESS,),
            "friction_stiction": (VELOCITY_STIFFNESS,),
        },
        warmup_s=0.3,
        # no state from the first samples: the press holds its position in closed loop, and a
        # displacement transducer's offset cannot be told from a position there; started at the
        # loop's equilibrium
        start_readings=(),
        fit_budget_s=10.0,
        screen_budget_s=6.0,
        not_applicable_reasons={
            "valve_dead_band": "the press's controller and valve are not modelled apart",
            "load_valve_nonlinear": "the press has no loading valve",
            "piston_ripple": "no hydrostatic unit",
            "bulk_modulus": "the closed loop hides the oil column; its stiffness is in the loop lag",
            "line_dynamics": "the closed loop hides the lines; their lag is in the loop lag",
            "supply_pressure_droop": "no supply model in the closed-loop actuator",
            "leakage_change": "no leakage path in the closed-loop actuator",
            "drive_current_noise": "the valve drive is inside the MTS controller",
        },
    )
