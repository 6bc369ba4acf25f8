"""The cylinder rig's gap diagnosis set-up: the rig with every effect of
``hil_plant.rigs.cylinder.effects`` attached, why it cannot carry the library's others, and what its
logs say at a run's start (``Rig.diagnosis.library`` names ``library``)."""

from __future__ import annotations

from hil_plant.gap.plants import GapPlant, library_plant
from hil_plant.rigs.cylinder.effects import library as composed_library
from hil_plant.rigs.spec import DiagnosisSpec, Rig

__all__ = ["library"]


def library(rig: Rig, spec: DiagnosisSpec) -> GapPlant:
    """The cylinder rig's gap plant (module docstring)."""
    return library_plant(
        rig,
        spec,
        composed_library(),
        not_applicable_reasons={
            "line_dynamics": "the rig's lines are lumped into the chamber volumes V01, V02 (as in the paper)",
            "piston_ripple": "the pump is a constant-flow source, the actuator a cylinder",
            "load_valve_nonlinear": "the cylinder rig has no loading valve",
        },
        start_readings=(
            ("p1_Pa", "p_a_bar"),
            ("p2_Pa", "p_b_bar"),
            ("ps_Pa", "p_supply_bar"),
            ("velocity_m_s", "velocity_mm_s"),
            ("position_m", "position_mm"),
        ),
        # the built-in PID's position filter starts at the measured position (in mm), as the rig's
        # own initial guess starts it at the configured one
        start_followers=(("pid_filter_mm", "position_m", 1000.0),),
    )
