"""``bulk_modulus``: air in the oil or compliant hoses, a softer, pressure-dependent stiffness.

    K_eff(p) = r K / (1 + beta_oil x_air p_atm^(1/n) / (n p_abs^(1 + 1/n))),   p_abs = p + p_atm

x_air = BULK_AIR (free air at atmospheric pressure, volume fraction), r = BULK_RATIO (hoses),
beta_oil = BULK_OIL, n = BULK_EXPONENT (``air_stiffness_factor``): the air's law, isothermal
(n = 1, the air's stiffness p_abs: slow pressure changes, the air keeps the oil's temperature) or
polytropic up to adiabatic (n = 1.4: fast ones; the air's stiffness n p_abs at its volume
x_air (p_atm / p_abs)^(1/n), so stiffer than isothermal air near atmospheric pressure and softer
high up, where it has shrunk less). n is a constant of the form, not fitted: the air fraction is
fitted under the law the rig's owner declares. Null: x_air = 0, r = 1 (n then acts on nothing).

How a real rig's fluid stiffness differs from the oil's datasheet modulus, and what covers it:

- free air in the oil (a stiffness that falls steeply at low pressure): x_air, under the air's law.
- compliant hoses or a softer (or stiffer) oil column, pressure-independent: the ratio r.
- the air's law, isothermal or polytropic: n, a constant of the form, not fitted. Its compliance
  goes as p^-(1 + 1/n): from p^-2 to p^-1.71 between n = 1 and 1.4, which over the pressures one
  12-16 s log spans trades off with x_air (a fitted n and x_air wander together along the fit's
  valley), so the owner's declared law stands and x_air is fitted under it.
- left out: a hose whose compliance falls with pressure (its wall stiffening as it swells): over a
  log's pressure range that is some tens of per cent of its compliance, which r with x_air takes
  (the air's term is a compliance falling with pressure too); the data cannot tell the two apart.
- left out: air in one volume only (one chamber, one line): the site gives every volume it covers
  the same x_air and r; the nominal re-fit's bulk modulus (the cylinder) takes a uniform stiffness
  error, and a per-volume fraction would be a member of its own with its own magnitude.
- left out: air that dissolves or comes out of solution with pressure (time constants of seconds
  to minutes: a 12-16 s log holds a constant free-air content), and the oil's modulus falling with
  temperature (slow against a log; the nominal re-fit's modulus takes a rig warmer than its config).
"""

from __future__ import annotations

from numba import njit

from hil_plant.effects.spec import Effect
from hil_plant.models.base import FloatArray
from hil_plant.models.compose import Attachment, EffectParam, Span, param

__all__ = [
    "AIR_EXPONENT",
    "AIR_FRACTION",
    "EFFECT",
    "P_ATM_PA",
    "STIFFNESS_RATIO",
    "air_stiffness_factor",
    "attach",
]

EFFECT = Effect(
    id="bulk_modulus",
    description="air in the oil or compliant hoses: a softer, pressure-dependent fluid stiffness",
    roles=("BULK_AIR", "BULK_RATIO", "BULK_OIL", "BULK_EXPONENT"),
)

P_ATM_PA = 1.0e5  # the atmospheric pressure that gauge pressures are read against

BULK_AIR = 0  # bound by hil_plant.models.compose
BULK_RATIO = 0
BULK_OIL = 0
BULK_EXPONENT = 0


@njit(cache=True)
def air_stiffness_factor(
    p_gauge_Pa: float, air_fraction: float, beta_oil_Pa: float, exponent: float = 1.0
) -> float:
    """K_eff / K of oil with entrained free air at gauge pressure p.

    The air (p V^n constant) of volume x_air at p_atm has the volume x_air (p_atm / p)^(1/n) and
    the compliance dV/dp = V / (n p) at p: isothermal n = 1, polytropic n > 1 (stiffer air).
    """
    if air_fraction <= 0.0:
        return 1.0
    # below 0.2 bar absolute the lumped air law is meaningless; the cavitation floor rules there
    p_abs = max(p_gauge_Pa + P_ATM_PA, 0.2e5)
    if exponent == 1.0:
        return 1.0 / (1.0 + beta_oil_Pa * air_fraction * P_ATM_PA / (p_abs * p_abs))
    compliance = air_fraction * (P_ATM_PA / p_abs) ** (1.0 / exponent) / (exponent * p_abs)
    return 1.0 / (1.0 + beta_oil_Pa * compliance)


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
AIR_FRACTION = Span(null=0.0, low=0.0, high=0.2, fit=(0.0, 0.05), probes=(3e-4, 3e-3), tolerance=2e-5)
STIFFNESS_RATIO = Span(
    null=1.0, low=0.01, high=10.0, fit=(0.02, 3.0), probes=(0.3,), log=True, tolerance=0.15
)
#: The air's polytropic exponent: 1 isothermal (the default), up to 1.4 adiabatic.
AIR_EXPONENT = Span(null=1.0, low=1.0, high=1.4)


def attach(*, oil_bulk_modulus: Span | None = None) -> Attachment:
    """Air in the oil and compliant hoses at a rig's site port_stiffness. The air's law reads the
    oil's bulk modulus: the rig's own where its site binds BULK_OIL, else a constant of the form
    (``oil_bulk_modulus``, the field ``gap_oil_bulk_modulus_Pa``)."""
    params: tuple[EffectParam, ...] = (
        param(role="BULK_AIR", name="gap_air_fraction", unit="1", span=AIR_FRACTION),
        param(role="BULK_RATIO", name="gap_stiffness_ratio", unit="1", span=STIFFNESS_RATIO),
        param(
            role="BULK_EXPONENT",
            name="gap_air_polytropic_exponent",
            unit="1",
            span=AIR_EXPONENT,
            fitted=False,
        ),
    )
    if oil_bulk_modulus is not None:
        oil = param(
            role="BULK_OIL", name="gap_oil_bulk_modulus_Pa", unit="Pa", span=oil_bulk_modulus, fitted=False
        )
        params = (*params, oil)
    return EFFECT.attachment(forms={"port_stiffness": port_stiffness}, params=params)
