"""``drive_current_noise``: a periodic fluctuation of the drive signal (amplifier or mains ripple;
Dasgupta 2006 sec. 5.2, Fig. 6).

    i_eff = i + a sin(2 pi f t) + b cos(2 pi f t)          t the clock state

a = DRIVE_SIN, b = DRIVE_COS, f = DRIVE_FREQ (``effects.current_ripple``). Null: a = b = 0.
"""

from __future__ import annotations

from hil_plant.effects.spec import Effect
from hil_plant.models.base import FloatArray
from hil_plant.models.effects import current_ripple

DRIVE_SIN = 0  # bound by hil_plant.models.compose
DRIVE_COS = 0
DRIVE_FREQ = 0
CLOCK = 0


def drive_command(command: float, x: FloatArray, u: FloatArray, p: FloatArray) -> float:
    """Form at site drive_command."""
    return command + current_ripple(x[CLOCK], p[DRIVE_SIN], p[DRIVE_COS], p[DRIVE_FREQ])


EFFECT = Effect(
    id="drive_current_noise",
    description="periodic fluctuation of the drive signal (amplifier or mains ripple)",
    roles=(
        "DRIVE_SIN",
        "DRIVE_COS",
        "DRIVE_FREQ",
        "CLOCK",
    ),
)
