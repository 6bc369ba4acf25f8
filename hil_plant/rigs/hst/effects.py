"""The effects the hst rig carries: each attached at its sites by its module's factory.

An effect's forms, physics and the parameters that are the same on every rig (the air fraction and
hose stiffness ratio, the Bouc-Wen shape) are in its module (``hil_plant.effects.<id>``); this rig
gives each factory its own states, units and ranges, a ``Span`` per parameter: its null value (the
effect absent), physical bounds (configs and faults are checked against them) and how the diagnosis
fits it (search range, probe magnitudes for the screen, the tolerance that ordinary spread
explains). ``library()`` composes the rig with all of them (the diagnosis's model), ``attach(ids)``
with some (a fault script's).

Numbers are physical scales of this rig class, not tuned to any test case: probes are clearly
visible magnitudes (a dead band of 0.3 / 1 / 2.5 mA for a 15 mA valve), tolerances what an ordinary
datasheet spread gives (leakage within about 30 %, stiffness within 15 %).
"""

from __future__ import annotations

from hil_plant.effects import (
    bulk_modulus,
    cross_port_relief,
    drive_current_noise,
    friction_stiction,
    leakage_change,
    line_dynamics,
    load_friction,
    load_valve_nonlinear,
    piston_ripple,
    supply_pressure_droop,
    valve_dead_band,
    valve_dynamics,
)
from hil_plant.effects.spec import ROTARY
from hil_plant.models.compose import Attachment, EffectLibrary, Span
from hil_plant.rigs.hst.equations import CAVITATION_FLOOR_PA, TEMPLATE

__all__ = ["ATTACHMENTS", "attach", "library"]


#: A worn clearance's leakage, cross-port or external: within about 30 % of its datasheet value is
#: ordinary spread
_WORN = Span(null=1.0, low=0.0, high=1000.0, fit=(0.05, 100.0), probes=(4.0,), log=True, tolerance=0.3)

#: In state order: the load's hysteresis state, then the clock (the ripples' phase), the lines, the
#: bristles' torque, then the supply accumulator's sag.
ATTACHMENTS: tuple[Attachment, ...] = (
    load_friction.attach(
        motion=ROTARY,
        speed_state="omega_rad_s",
        yield_level=Span(null=0.0, low=0.0, high=100.0, fit=(0.0, 30.0), probes=(0.7, 2.5), tolerance=0.1),
        travel=Span(null=0.05, low=1e-5, high=10.0, fit=(1e-3, 3.0), start=0.05, log=True),
        sliding_speed=0.5,
    ),
    piston_ripple.attach(
        amplitude=Span(null=0.0, low=-0.5, high=0.5, fit=(-0.2, 0.2), probes=(0.01,), tolerance=0.002),
        pistons=9,
        angle_state="angle_rad",
        forced_states=("Pmi_Pa", "Pmo_Pa", "omega_rad_s"),
    ),
    line_dynamics.attach(
        inertance=Span(
            null=0.0, low=0.0, high=1e12, fit=(1.0e6, 1.0e10), probes=(3e7, 3e8), log=True, tolerance=2.0e6
        ),
        resistance=Span(null=1.0e9, low=0.0, high=1e13),
        spool_state="spool_mA",
        port_states=("Pmi_Pa", "Pmo_Pa"),
        pressure_scale_Pa=1.0e6,
        flow_scale_m3_s=1.0e-5,
        cavitation_floor_Pa=CAVITATION_FLOOR_PA,
    ),
    # a lap of 0.3 / 1 / 2.5 mA is clearly visible on a 15 mA valve
    valve_dead_band.attach(
        width=Span(null=0.0, low=0.0, high=15.0, fit=(0.0, 10.0), probes=(0.3, 1.0, 2.5), tolerance=0.05),
        unit="mA",
        suffix="mA",
    ),
    # the static map, or the shaft seals' and pistons' bristles (LuGre) in place of the rig's
    # Coulomb term; a shaft logged still or creeping has its bearings and seals holding the net torque
    friction_stiction.attach(
        motion=ROTARY,
        speed_state="omega_rad_s",
        breakaway=Span(null=0.0, low=0.0, high=100.0, fit=(0.0, 30.0), probes=(1.0, 4.0), tolerance=0.2),
        stribeck_speed=Span(
            null=1.0, low=1e-3, high=100.0, fit=(0.05, 30.0), probes=(0.7, 1.5, 3.0), start=3.0, log=True
        ),
        # bristles that bend a milliradian under the rig's 2.5 N m of Coulomb friction, damped to a
        # sixth of critical on the motor's and pump's 0.014 kg m^2 (2 sqrt(sigma_0 J) / 6); the
        # presliding resonance moves with the stiffness, so the screen probes it in half-decades
        bristles=friction_stiction.Bristles(
            stiffness=Span(
                null=2.5e3,
                low=1.0,
                high=1.0e7,
                fit=(10.0, 1.0e6),
                probes=(8.0e2, 2.5e3, 8.0e3, 2.5e4),
                start=2.5e3,
                log=True,
            ),
            damping=Span(null=2.0, low=1.0e-3, high=1.0e4, fit=(1.0e-2, 1.0e3), start=2.0, log=True),
            force_scale=1.0,
        ),
    ),
    load_valve_nonlinear.attach(
        crack=Span(null=0.0, low=0.0, high=5e7, fit=(0.0, 5.0e6), probes=(2e5, 8e5), tolerance=2.0e4),
        full_open=Span(null=0.0, low=0.0, high=5e7, fit=(0.0, 5.0e6), probes=(3e5, 10e5), tolerance=2.0e4),
        sharpness=Span(null=3.0, low=1.0, high=10.0, start=3.0, log=True),
        # the orifice law's share (1: a plain throttle) and the drop at which it passes what the
        # linear law passes: about the load's drop at mid speed (0.4 bar .. 100 bar)
        orifice=Span(null=0.0, low=0.0, high=1.0, probes=(0.5, 1.0), tolerance=0.03),
        orifice_match=Span(null=5.0e5, low=1.0e3, high=1.0e8, fit=(4.0e4, 1.0e7), start=5.0e5, log=True),
        # the throttle's flow exponent, from a sharp edge's 1/2 up towards the laminar 1 (at 1 the
        # throttle is the linear law, so its fit stops short of it)
        orifice_exponent=Span(null=0.5, low=0.5, high=1.0, fit=(0.5, 0.85), start=0.5),
    ),
    bulk_modulus.attach(oil_bulk_modulus=Span(null=1.5e9, low=1e8, high=1e10)),
    valve_dynamics.attach_second_order(
        wn_ratio=Span(
            null=1.0, low=0.01, high=10.0, fit=(0.05, 5.0), probes=(0.4, 2.5), log=True, tolerance=0.15
        ),
        zeta_ratio=Span(
            null=1.0, low=0.05, high=20.0, fit=(0.1, 10.0), probes=(0.3, 2.5), log=True, tolerance=0.15
        ),
    ),
    supply_pressure_droop.attach(
        droop=Span(null=0.0, low=0.0, high=1e13, fit=(0.0, 5e11), probes=(1e10, 4e10), tolerance=1e9),
        # a supply line's turbulent loss: 1e14 Pa s^2/m^6 costs 10 bar at 6 l/min
        line_loss=supply_pressure_droop.line_loss(probes=(3e13, 1.5e14), tolerance=1e13),
        # the line's laminar loss, a shape of the line: 5e9 Pa s/m^3 is 5 bar at 6 l/min, and the
        # fit's range reaches 60 bar there; it starts at none, the line the screen probed
        line_laminar=Span(null=0.0, low=0.0, high=1e13, fit=(0.0, 6e10), tolerance=2e8),
        # an accumulator's stiffness n p / V at the set pressure: 1.5e10 Pa/m^3 is a 1 l gas
        # volume at 100 bar, 1.5e11 a 0.1 l one (towards a pump-limited supply)
        accumulator=Span(
            null=0.0, low=0.0, high=1e14, fit=(0.0, 1e13), probes=(1.5e10, 1.5e11), tolerance=1e9
        ),
        # the pump that refills it: about the flow the motor takes at mid speed (6 l/min)
        pump_flow=Span(null=1.0e-4, low=1.0e-7, high=0.1, fit=(1.0e-5, 1.0e-3), start=1.0e-4, log=True),
        gas_exponent=Span(null=1.4, low=1.0, high=1.67),
        compensator_band=Span(null=0.2e5, low=1e3, high=1e7),
        sag_scale_Pa=1.0e6,
        metering_states=("spool_mA",),
        fed_states=("Pmi_Pa", "Pmo_Pa", "p_valve_a_Pa", "p_valve_b_Pa"),
    ),
    leakage_change.attach(
        cross_factor=_WORN,
        external_factor=_WORN,
        # the motor's clearances from laminar (1) to an orifice's (0.5), matched at half the supply
        exponent=Span(null=1.0, low=0.5, high=1.0, start=1.0),
        reference_Pa=Span(null=50.0e5, low=1.0e5, high=1.0e8),
    ),
    drive_current_noise.attach(
        command="current",
        unit="mA",
        suffix="mA",
        amplitude=Span(null=0.0, low=-20.0, high=20.0, fit=(-5.0, 5.0), probes=(0.2,), tolerance=0.02),
        frequency=Span(null=0.0, low=0.0, high=500.0, fit=(0.5, 450.0), start=50.0),
        # the ripple's phase drives the spool through wn^2
        driven_state="spool_rate_mA_s",
    ),
    # a rig element, not a suspect: the reliefs across the motor's ports a bench config switches
    # on (configs/hst_bench.yaml); off (no gain) they are the paper's motor
    cross_port_relief.attach(
        crack=Span(null=1.2e7, low=1.0e5, high=1.0e8),
        gain=Span(null=0.0, low=0.0, high=1.0e-7),
    ),
)

_LIBRARY = EffectLibrary("hst", TEMPLATE, ATTACHMENTS)
#: the hst rig with every effect attached (the diagnosis's model), and with some of them
library = _LIBRARY.library
attach = _LIBRARY.attach
