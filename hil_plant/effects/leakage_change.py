"""``leakage_change``: internal and external leakage other than nominal (worn clearances).

    Q_cross = f_cross (p_in - p_out) / R_cross,   Q_ext = f_ext p / R_ext          f = 1 nominal

f_cross = LEAK_CROSS_FACTOR, f_ext = LEAK_EXTERNAL_FACTOR; R_cross, R_ext the rig's resistances
(R_CROSS, R_EXTERNAL). Null: both factors 1. As conductances (a valve's null leakage g, a piston's
cross-port leakage k)::

    g_eff = f_null g,   k_eff = k + k_added          f_null = LEAK_NULL_FACTOR, k_added = LEAK_CROSS_ADDED

A leak path's law (``hil_plant.models.flow_law``): each of the paths above passes

    Q = G p_ref h(dp / p_ref),   h(r) = sign(r) |r|^a  (a C1 odd cubic below dp_lam)

G its conductance (f / R, or k_eff), p_ref = LEAK_REFERENCE (Pa, a constant of the rig: the drop
where the law passes what the laminar law passes, so the factors keep their meaning there), a =
LEAK_EXPONENT (1 laminar, 0.5 turbulent), dp_lam = DP_LAM the rig's orifice transition. Null a = 1:
the laminar law above, exactly.

How a real rig's leakage differs from this form, and what covers it:

- *Its law* (how it scales with the drop): a long narrow clearance (piston in bore, spool in
  sleeve) is laminar, Q ~ dp; a short one, a worn edge or a scored port plate tends to an orifice,
  Q ~ sqrt(dp). Covered by the exponent a in 0.5..1, a shape of the form (fitted, ``magnitude=False``),
  on the hst's motor paths (site leakage: cross-port and external together, one clearance class)
  and on the cylinder's piston cross-port path (site cross_leakage).
- *Where it acts*: across the motor's ports (cross), from each port to its case (external), past
  the piston, through the valve at null. Each is a member: the cross and external factors, the
  added piston conductance, the null factor. A leak from one port only (a weeping fitting) is left
  out: the hst runs its logs one way round, the outlet near the boost pressure, so a one-sided leak
  at the inlet shows as the symmetric external factor within what 12-16 s of logs tell apart.
- *Its size*: the factors and the added conductance (the magnitudes).
- *Symmetry*: the laws are odd in the drop (a clearance passes either way alike); an asymmetric
  clearance is left out for the reason above.
- *Dynamics of its own*: none; a leak path's oil has no inertia worth a state at these flows.
- *What it depends on*: the drop alone. Temperature (the oil's viscosity scales a laminar leak by a
  factor of 2-3 from cold to hot) shows as the factors over a log whose temperature is held; a drift
  within a log is left out (no log carries the oil temperature). The valve's null leakage law (an
  exponent on g) is left out: at the rig's 1e-13 m^3/(s Pa) it passes 0.03 l/min at the supply,
  seen only through the chamber pressures at a centred spool, where the drops P -> A and A -> T sit
  near half the supply, so its factor covers the drops such logs visit.
"""

from __future__ import annotations

from hil_plant.effects.spec import Effect
from hil_plant.models.base import FloatArray
from hil_plant.models.compose import Attachment, EffectParam, Span, param
from hil_plant.models.flow_law import power_law_flow

__all__ = ["ACTS_ON", "EFFECT", "attach", "attach_conductances", "cross_leakage"]

EFFECT = Effect(
    id="leakage_change",
    description="internal and external leakage other than nominal (wear)",
    roles=(
        "LEAK_CROSS_FACTOR",
        "LEAK_EXTERNAL_FACTOR",
        "R_EXTERNAL",
        "R_CROSS",
        "LEAK_NULL_FACTOR",
        "LEAK_CROSS_ADDED",
        "LEAK_EXPONENT",
        "LEAK_REFERENCE",
        "DP_LAM",
    ),
)

#: What each parameter does to the rig quantity its site binds under a role: a factor on that
#: quantity's leakage conductance (a resistance's 1 / R), or a conductance added to it. A ``leakage``
#: fault on that quantity is this effect (``hil_plant.faults.plant.Leakage``).
ACTS_ON: dict[str, tuple[str, str]] = {
    "LEAK_CROSS_FACTOR": ("R_CROSS", "factor"),
    "LEAK_EXTERNAL_FACTOR": ("R_EXTERNAL", "factor"),
    "LEAK_NULL_FACTOR": ("G_NULL", "factor"),
    "LEAK_CROSS_ADDED": ("K_CROSS", "added"),
}

LEAK_CROSS_FACTOR = 0  # bound by hil_plant.models.compose
LEAK_EXTERNAL_FACTOR = 0
R_EXTERNAL = 0
R_CROSS = 0
LEAK_NULL_FACTOR = 0
LEAK_CROSS_ADDED = 0
LEAK_EXPONENT = 0
LEAK_REFERENCE = 0
DP_LAM = 0


def leakage(p_in_Pa: float, p_out_Pa: float, p: FloatArray) -> tuple[float, float, float]:
    """Form at site leakage: (external at the inlet, external at the outlet, cross-port), m^3/s,
    each path's flow a power a of its drop (laminar at the null a = 1)."""
    exponent = p[LEAK_EXPONENT]
    if exponent != 1.0:
        g_external = p[LEAK_EXTERNAL_FACTOR] / p[R_EXTERNAL]
        g_cross = p[LEAK_CROSS_FACTOR] / p[R_CROSS]
        p_ref, dp_lam = p[LEAK_REFERENCE], p[DP_LAM]
        return (
            power_law_flow(g_external, p_in_Pa, p_ref, exponent, dp_lam),
            power_law_flow(g_external, p_out_Pa, p_ref, exponent, dp_lam),
            power_law_flow(g_cross, p_in_Pa - p_out_Pa, p_ref, exponent, dp_lam),
        )
    leak_in = p[LEAK_EXTERNAL_FACTOR] * p_in_Pa / p[R_EXTERNAL]
    leak_out = p[LEAK_EXTERNAL_FACTOR] * p_out_Pa / p[R_EXTERNAL]
    leak_cross = p[LEAK_CROSS_FACTOR] * (p_in_Pa - p_out_Pa) / p[R_CROSS]
    return leak_in, leak_out, leak_cross


def leakage_conductances(g_null_m3_s_Pa: float, k_cross_m3_s_Pa: float, p: FloatArray) -> tuple[float, float]:
    """Form at site leakage_conductances (a valve's null leakage and a piston's cross-port
    leakage as conductances): g_eff = f_null g, k_eff = k + k_added."""
    return g_null_m3_s_Pa * p[LEAK_NULL_FACTOR], k_cross_m3_s_Pa + p[LEAK_CROSS_ADDED]


def cross_leakage(k_cross_m3_s_Pa: float, p_a_Pa: float, p_b_Pa: float, p: FloatArray) -> float:
    """Form at site cross_leakage (the flow past a piston from side A to side B, m^3/s, of the
    conductance the site leakage_conductances gave): a power a of the drop, laminar at a = 1."""
    exponent = p[LEAK_EXPONENT]
    if exponent != 1.0:
        return power_law_flow(k_cross_m3_s_Pa, p_a_Pa - p_b_Pa, p[LEAK_REFERENCE], exponent, p[DP_LAM])
    return k_cross_m3_s_Pa * (p_a_Pa - p_b_Pa)


def _law(exponent: Span, reference_Pa: Span) -> tuple[EffectParam, EffectParam]:
    """a, the leak paths' flow exponent (a shape), and p_ref, where their law is matched to the
    laminar one (a constant of the rig)."""
    return (
        param(role="LEAK_EXPONENT", name="gap_leak_flow_exponent", unit="1", span=exponent, magnitude=False),
        param(
            role="LEAK_REFERENCE", name="gap_leak_reference_Pa", unit="Pa", span=reference_Pa, fitted=False
        ),
    )


def attach(*, cross_factor: Span, external_factor: Span, exponent: Span, reference_Pa: Span) -> Attachment:
    """Leakage through a rig's resistances (site leakage, whose R_CROSS and R_EXTERNAL the rig
    binds, and DP_LAM elsewhere): the cross-port and external flows times their factors, all
    paths following the flow exponent a matched at p_ref."""
    return EFFECT.attachment(
        forms={"leakage": leakage},
        params=(
            param(role="LEAK_CROSS_FACTOR", name="gap_cross_leak_factor", unit="1", span=cross_factor),
            param(
                role="LEAK_EXTERNAL_FACTOR", name="gap_external_leak_factor", unit="1", span=external_factor
            ),
            *_law(exponent, reference_Pa),
        ),
    )


def attach_conductances(
    *, cross_added: Span, null_factor: Span, exponent: Span, reference_Pa: Span
) -> Attachment:
    """Leakage as conductances (site leakage_conductances): a cross-port conductance added past the
    piston (m^3/(s Pa)), and the valve's null leakage times a factor; the piston's path follows the
    flow exponent a matched at p_ref (site cross_leakage, whose DP_LAM the rig binds)."""
    return EFFECT.attachment(
        forms={"leakage_conductances": leakage_conductances, "cross_leakage": cross_leakage},
        params=(
            param(
                role="LEAK_CROSS_ADDED", name="gap_cross_leak_m3_s_Pa", unit="m^3/(s Pa)", span=cross_added
            ),
            param(role="LEAK_NULL_FACTOR", name="gap_null_leak_factor", unit="1", span=null_factor),
            *_law(exponent, reference_Pa),
        ),
    )
