"""``bulk_modulus``: air in the oil or compliant hoses, a softer, pressure-dependent stiffness.

    K_eff(p) = r K / (1 + beta_oil x_air p_atm^(1/n) / (n p_abs^(1 + 1/n))),   p_abs = p + p_atm

x_air = BULK_AIR (free air at atmospheric pressure, volume fraction), r = BULK_RATIO (hoses),
beta_oil = BULK_OIL, n = BULK_EXPONENT (``effects.air_stiffness_factor``): the air's law, isothermal
(n = 1, the air's stiffness p_abs: slow pressure changes, the air keeps the oil's temperature) or
polytropic up to adiabatic (n = 1.4: fast ones; the air's stiffness n p_abs at its volume
x_air (p_atm / p_abs)^(1/n), so stiffer than isothermal air near atmospheric pressure and softer
high up, where it has shrunk less). n is a constant of the form, not fitted: the air fraction is
fitted under the law the rig's owner declares. Null: x_air = 0, r = 1 (n then acts on nothing).
"""

from __future__ import annotations

from hil_plant.effects.spec import Effect
from hil_plant.models.base import FloatArray
from hil_plant.models.compose import EffectParam
from hil_plant.models.effects import air_stiffness_factor

BULK_AIR = 0  # bound by hil_plant.models.compose
BULK_RATIO = 0
BULK_OIL = 0
BULK_EXPONENT = 0


def port_stiffness(stiffness_Nm5: float, p_gauge_Pa: float, p: FloatArray) -> float:
    """Form at site port_stiffness."""
    return (
        stiffness_Nm5
        * p[BULK_RATIO]
        * air_stiffness_factor(p_gauge_Pa, p[BULK_AIR], p[BULK_OIL], p[BULK_EXPONENT])
    )


#: The effect's dimensionless parameters, the same on every rig: free air up to 20 % (searched up
#: to 5 %; 2e-5 is within what dissolved air and a datasheet modulus explain), hoses 0.01..10 times
#: as stiff as the oil column (15 % is an ordinary spread).
AIR_FRACTION = EffectParam(
    "BULK_AIR", "gap_air_fraction", "1", 0.0, 0.0, 0.2, 0.0, 0.05, probes=(3e-4, 3e-3), tolerance=2e-5
)
STIFFNESS_RATIO = EffectParam(
    "BULK_RATIO",
    "gap_stiffness_ratio",
    "1",
    1.0,
    0.01,
    10.0,
    0.02,
    3.0,
    probes=(0.3,),
    log=True,
    tolerance=0.15,
)
#: The air's polytropic exponent: 1 isothermal (the default, the law the library fitted so far),
#: up to 1.4 adiabatic.
AIR_EXPONENT = EffectParam("BULK_EXPONENT", "gap_air_polytropic_exponent", "1", 1.0, 1.0, 1.4, fitted=False)


EFFECT = Effect(
    id="bulk_modulus",
    description="air in the oil or compliant hoses: a softer, pressure-dependent fluid stiffness",
    roles=(
        "BULK_AIR",
        "BULK_RATIO",
        "BULK_OIL",
        "BULK_EXPONENT",
    ),
)
