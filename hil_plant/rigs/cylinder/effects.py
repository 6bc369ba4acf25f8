"""The effects the cylinder rig carries: each attached at its sites by its module's factory.

As for the hst rig (``hil_plant.rigs.hst.effects``): the forms, physics and the parameters the same
on every rig are in each effect's module; this rig gives each factory its states, units and a
``Span`` per parameter. Probes are clearly visible magnitudes for a +-100 % valve on a 200 mm stroke
(a dead band of 2 / 6 / 15 % of the spool travel), tolerances what an ordinary datasheet spread gives.
"""

from __future__ import annotations

from hil_plant.effects import (
    bulk_modulus,
    drive_current_noise,
    friction_stiction,
    leakage_change,
    load_friction,
    supply_pressure_droop,
    valve_dead_band,
    valve_dynamics,
)
from hil_plant.effects.spec import LINEAR
from hil_plant.models.compose import Attachment, EffectLibrary, Span
from hil_plant.rigs.cylinder.equations import TEMPLATE

__all__ = ["ATTACHMENTS", "attach", "library"]

#: In state order: the clock (the command ripple's phase), then the load's hysteresis state.
ATTACHMENTS: tuple[Attachment, ...] = (
    drive_current_noise.attach(
        command="cmd",
        unit="%",
        suffix="pct",
        amplitude=Span(null=0.0, low=-100.0, high=100.0, fit=(-50.0, 50.0), probes=(1.0,), tolerance=0.1),
        frequency=Span(null=0.0, low=0.0, high=500.0, fit=(0.5, 450.0), start=50.0),
        # the command ripple's phase drives the spool
        driven_state="spool_frac",
    ),
    load_friction.attach(
        motion=LINEAR,
        speed_state="velocity_m_s",
        yield_level=Span(null=0.0, low=0.0, high=1e6, fit=(0.0, 5000.0), probes=(20.0, 80.0), tolerance=2.0),
        travel=Span(null=2.0e-4, low=1e-7, high=1.0, fit=(1e-6, 1e-2), start=2e-4, log=True),
        sliding_speed=1.0e-3,
    ),
    # a lap of 2 / 6 / 15 % of the spool's travel
    valve_dead_band.attach(
        width=Span(null=0.0, low=0.0, high=0.5, fit=(0.0, 0.3), probes=(0.02, 0.06, 0.15), tolerance=0.003),
        unit="1",
        suffix="frac",
        # the spool's opening is a fraction of its full travel
        full_opening=Span(null=1.0, low=1.0, high=1.0),
    ),
    # the static map, or the seals' bristles (LuGre) in place of the rig's Coulomb term; a piston
    # logged settled or creeping has its seals holding the chambers' net force
    friction_stiction.attach(
        motion=LINEAR,
        speed_state="velocity_m_s",
        breakaway=Span(null=0.0, low=0.0, high=1e5, fit=(0.0, 2000.0), probes=(20.0, 80.0), tolerance=2.0),
        stribeck_speed=Span(null=0.01, low=1e-6, high=10.0, fit=(1e-4, 0.5), start=0.01, log=True),
        # a seal's bristles: 1e6 N/m bends them 15 um under the rig's 15 N of Coulomb friction,
        # and 1e3 N s/m damps the 10 kg piston on them to a sixth of critical; the piston's
        # presliding resonance moves with the stiffness, and a fit started half a decade
        # from it finds it seldom, so the screen probes it in half-decades
        bristles=friction_stiction.Bristles(
            stiffness=Span(
                null=1.0e6,
                low=1.0e2,
                high=1.0e10,
                fit=(1.0e4, 1.0e8),
                probes=(3.0e5, 1.0e6, 3.0e6, 1.0e7),
                start=1.0e6,
                log=True,
            ),
            damping=Span(null=1.0e3, low=1.0, high=1.0e6, fit=(10.0, 1.0e5), start=1.0e3, log=True),
            force_scale=10.0,
        ),
    ),
    # the air's law uses the rig's own oil bulk modulus (the port_stiffness site binds BULK_OIL)
    bulk_modulus.attach(),
    # two families, fitted apart: a slower (or faster) spool, and a spool whose pilot stage
    # bounds its speed on large commands (the DDV633's 2.3 ms lag passes full travel in about
    # 10 ms: a slew time of 0.2 s shows on a fast move, never on the steps' few per cent)
    valve_dynamics.attach_first_order(
        lag=valve_dynamics.lag_ratio(probes=(0.4, 3.0), tolerance=0.15),
        lag_field="gap_tau_ratio",
        slew=valve_dynamics.slew_time(probes=(0.2,), tolerance=0.01),
    ),
    # four forms, fitted apart: a pump that delivers a fixed share of its flow, or one whose
    # slip grows with the pressure it works against (either way the supply sags once the
    # valve draws more than it gives), a supply line that loses pressure with the flow drawn
    # (the pump's gauge reads ps, the valve's P port sees less), and an accumulator on the
    # supply (a fast move draws on its gas, and the pump refills it after)
    supply_pressure_droop.attach_pumped(
        flow_ratio=Span(
            null=1.0, low=0.0, high=10.0, fit=(0.05, 2.0), probes=(0.6,), log=True, tolerance=0.05
        ),
        # 2e-12 m^3/(s Pa) slips 0.68 l/min (18 % of the 3.8 l/min) at the 57 bar relief
        # setting, and the tolerance 4.5 %, as the ratio's; the fit's range reaches a pump that
        # gives nothing there
        slip=Span(null=0.0, low=0.0, high=1e-10, fit=(0.0, 1.2e-11), probes=(2e-12, 6e-12), tolerance=5e-13),
        # 5e13 Pa s^2/m^6 costs 5 bar at 6 l/min, 20 bar at the 12 l/min of a fast move
        line_loss=supply_pressure_droop.line_loss(probes=(1e13, 5e13), tolerance=2e12),
        # the hose's laminar loss, a shape of the line: 5e9 Pa s/m^3 is 5 bar at 6 l/min, and
        # the fit's range reaches 60 bar there; it starts at none, the line the screen probed
        line_laminar=Span(null=0.0, low=0.0, high=1e13, fit=(0.0, 6e10), tolerance=2e8),
        # the gas at the relief setting (n p / V_g, against the node's 1.5e13 Pa/m^3 of oil):
        # 0.02 l is 4e11 Pa/m^3, 0.2 l takes a fast move's 4 cm^3 for 2 bar; 2 ml (4e12) is
        # what the supply hose's own compliance may be, which the config guesses (0.1 l)
        accumulator_gas=Span(
            null=0.0, low=0.0, high=0.01, fit=(0.0, 2.0e-3), probes=(2.0e-5, 2.0e-4), tolerance=2.0e-6
        ),
        gas_exponent=Span(null=1.4, low=1.0, high=1.67),
    ),
    leakage_change.attach_conductances(
        cross_added=Span(
            null=0.0, low=0.0, high=1e-8, fit=(0.0, 1e-9), probes=(2e-12, 2e-11), tolerance=1e-13
        ),
        null_factor=Span(null=1.0, low=0.0, high=1e4, fit=(0.0, 1000.0), probes=(10.0,), tolerance=0.5),
        # the piston seal's clearance from laminar (1) to an orifice's (0.5), matched at half the
        # relief setting
        exponent=Span(null=1.0, low=0.5, high=1.0, start=1.0),
        reference_Pa=Span(null=30.0e5, low=1.0e5, high=1.0e8),
    ),
)

_LIBRARY = EffectLibrary("cylinder", TEMPLATE, ATTACHMENTS)
#: the cylinder rig with every effect attached (the diagnosis's model), and with some of them
library = _LIBRARY.library
attach = _LIBRARY.attach
