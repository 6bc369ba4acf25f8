"""``drive_current_noise``: a periodic fluctuation of the drive signal (amplifier or mains ripple;
Dasgupta 2006 sec. 5.2, Fig. 6).

    i_eff = i + a sin(2 pi f t) + b cos(2 pi f t)          t the clock state (``current_ripple``)

a = DRIVE_SIN, b = DRIVE_COS (the drive signal's unit: mA of a coil current, % of a valve command),
f = DRIVE_FREQ (Hz). Null: a = b = 0. The ripple is linear in a and b: the diagnosis screens it by
superposing their changes.

How a real drive signal's fluctuation differs from the form, and what covers it:

- its frequency and phase: f (fitted, taken from the residual's spectral lines) and a, b.
- where it acts: on the drive signal before the spool, so the spool's own dynamics filter it (a
  ripple after the spool, in the flow, is ``piston_ripple``'s).
- left out: a ripple in proportion to the drive signal (an amplifier whose supply ripples): on a
  log whose command dwells away from zero it is an additive line of the mean command's size,
  which a and b take; near zero it vanishes, and the logs hold too little of it to tell the two
  apart.
- left out: the line's harmonics (mains at 50 Hz with 100 and 150 Hz): one line per fit, the
  strongest the residual shows; the others stay in the remainder the report names.
- left out: broadband noise on the drive signal: random, not a deterministic effect a fit can
  reproduce; it is part of the noise floor.
"""

from __future__ import annotations

import math

from numba import njit

from hil_plant.effects.spec import Effect
from hil_plant.models.base import FloatArray
from hil_plant.models.compose import Attachment, Span, param

__all__ = ["EFFECT", "attach", "current_ripple"]

EFFECT = Effect(
    id="drive_current_noise",
    description="periodic fluctuation of the drive signal (amplifier or mains ripple)",
    roles=("DRIVE_SIN", "DRIVE_COS", "DRIVE_FREQ", "CLOCK"),
)

DRIVE_SIN = 0  # bound by hil_plant.models.compose
DRIVE_COS = 0
DRIVE_FREQ = 0
CLOCK = 0


@njit(cache=True)
def current_ripple(time_s: float, sin_amp: float, cos_amp: float, frequency_hz: float) -> float:
    """The periodic fluctuation added to the drive signal at ``time_s``."""
    if frequency_hz <= 0.0:
        return 0.0
    phase = 2.0 * math.pi * frequency_hz * time_s
    return sin_amp * math.sin(phase) + cos_amp * math.cos(phase)


def drive_command(command: float, x: FloatArray, u: FloatArray, p: FloatArray) -> float:
    """Form at site drive_command."""
    return command + current_ripple(x[CLOCK], p[DRIVE_SIN], p[DRIVE_COS], p[DRIVE_FREQ])


def attach(
    *, command: str, unit: str, suffix: str, amplitude: Span, frequency: Span, driven_state: str
) -> Attachment:
    """The ripple at a rig's site drive_command: the amplitudes a and b (``amplitude``, in the
    drive signal's ``unit``; fields ``gap_<command>_sin_<suffix>``, ``gap_<command>_cos_<suffix>``)
    and its frequency (a shape, ``gap_<command>_freq_Hz``). Its phase, the clock, drives
    ``driven_state`` (the Jacobian's column)."""
    return EFFECT.attachment(
        forms={"drive_command": drive_command},
        params=(
            param(role="DRIVE_SIN", name=f"gap_{command}_sin_{suffix}", unit=unit, span=amplitude),
            param(role="DRIVE_COS", name=f"gap_{command}_cos_{suffix}", unit=unit, span=amplitude),
            param(
                role="DRIVE_FREQ", name=f"gap_{command}_freq_Hz", unit="Hz", span=frequency, magnitude=False
            ),
        ),
        jacobian={"time_s": (driven_state,)},
        clock=True,
        screen="linear",
    )
