"""Friction: viscous plus a regularised Coulomb (and optional Stribeck) term.

Equations (symbols, SI units)::

    F_f(v) = F_c * tanh(v / v_s) + c * v                      (Hancu 2005 eq. 13; Dasgupta 2006
                                                               eq. 3.6 terms Tst and Rl*omega)
    F_f(v) += (F_s - F_c) * exp(-(v / v_str)^2) * tanh(v / v_s)     Stribeck hump, when F_s > F_c

    F_c   Coulomb friction force (N) or torque (N m)
    c     viscous coefficient, N s/m or N m s/rad
    v_s   regularisation speed, m/s or rad/s: below it the Coulomb term grows linearly
    F_s   static (breakaway) friction, same unit as F_c; v_str the Stribeck speed

A sign(v) Coulomb law is not well posed at v = 0 for an ODE solver. tanh(v/v_s) makes it a steep but
finite viscous law below v_s: the shaft or piston creeps at speeds of order v_s*atanh(F/F_c) when the
driving force is below F_c, instead of sticking exactly. v_s is a documented model parameter, chosen
small against the speeds the papers report (0.05 rad/s against 30..90 rad/s; 5 mm/s against
~300 mm/s).
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=False)
def friction_force(
    speed: float,
    coulomb: float,
    viscous: float,
    v_reg: float,
    static: float,
    v_stribeck: float,
) -> float:
    """Friction opposing ``speed`` (force or torque, in the unit of ``coulomb``)."""
    direction = math.tanh(speed / v_reg)
    force = coulomb * direction + viscous * speed
    if static > coulomb and v_stribeck > 0.0:
        ratio = speed / v_stribeck
        force += (static - coulomb) * math.exp(-ratio * ratio) * direction
    return force
