"""Fixed-displacement axial piston motor and pump (Dasgupta 2006 eqs. 3.4-3.8, 3.11-3.14).

Equations (symbols, SI units)::

    motor port flow balance (eqs. 3.4, 3.5):
        Pmi' = Kpm (V1 - Vlkg1 - Vilkg - Dm w)
        Pmo' = Kpm (Vilkg + Dm w - Vlkg2 - V2)
    leakages (eqs. 3.11, 3.14):
        Vlkg1 = Pmi / Rlkg,   Vlkg2 = Pmo / Rlkg      external, to drain
        Vilkg = (Pmi - Pmo) / Ripl                    cross-port
    shaft torque balance (eqs. 3.6, 3.7):
        J w' = (Pmi - Pmo) Dm - Tst(w) - Rl w - Dp (Ppp - Pbp)
    loading pump plenum (eq. 3.8, Ppp = Kpp Vpp):
        Ppp' = Kpp (Dp w - Vpl)

    Pmi, Pmo  motor inlet/outlet pressure, Pa;  Ppp pump plenum pressure, Pa;  Pbp boost, Pa
    V1, V2    valve flows into the inlet / out of the outlet, m^3/s;  Vpl loading valve flow, m^3/s
    Dm, Dp    displacement, m^3/rad;  Kpm, Kpp bulk stiffness, N/m^5;  Rlkg, Ripl N s/m^5
    J kg m^2;  Rl N m s/rad;  Tst N m (regularised Coulomb, ``hil_plant.models.friction``);  w rad/s
"""

from __future__ import annotations

from numba import njit


@njit(cache=False)
def motor_leakages(
    p_in_Pa: float, p_out_Pa: float, r_external_Nsm5: float, r_cross_Nsm5: float
) -> tuple[float, float, float]:
    """(external leak at the inlet, external leak at the outlet, cross-port leak), m^3/s."""
    return p_in_Pa / r_external_Nsm5, p_out_Pa / r_external_Nsm5, (p_in_Pa - p_out_Pa) / r_cross_Nsm5


@njit(cache=False)
def displacement_torque(p_high_Pa: float, p_low_Pa: float, displacement_m3_rad: float) -> float:
    """Ideal torque of a hydrostatic unit, N m."""
    return (p_high_Pa - p_low_Pa) * displacement_m3_rad
