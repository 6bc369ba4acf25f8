"""``sensor_bias_gain``: the calibration gain and offset of a transducer.

    y_meas = g_s y + b_s              g_s the gain (1), b_s the offset of signal s (its unit)

It acts on the readings, not the plant: the diagnosis applies it after the simulation
(``hil_plant.gap.evaluate``) and screens each transducer's gain and offset as columns of the
readings. Each has a tolerance of 1 % (of the gain; of the signal's measured range): a
transducer's usual accuracy, within which a calibration error is ordinary spread, not a missing
effect. Null: g_s = 1, b_s = 0.

How a real transducer's calibration differs from the form, and what covers it:

- an offset and a gain per signal: b_s and g_s (one transducer at a time, as the screen tries them).
- left out: a transducer's nonlinearity (a quadratic term): a pressure transducer's is about
  0.1-0.5 % of its full scale, within the 1 % tolerance the gain and offset already have, so a
  fitted curvature would explain nothing the diagnosis reports.
- left out: hysteresis of the transducer and an offset drifting with temperature: of the same
  size as its nonlinearity, or slow against a 12-16 s log (a drifted offset is the offset b_s).
"""

from __future__ import annotations

from hil_plant.effects.spec import Effect
from hil_plant.models.base import FloatArray
from hil_plant.models.compose import EffectParam, Span, param

__all__ = ["EFFECT", "SCREEN", "calibrated", "parameters"]

EFFECT = Effect(
    id="sensor_bias_gain",
    description="calibration offset and gain of a transducer",
    acts_on="readings",
)

#: the diagnosis screens each transducer's gain and offset alone, as columns of the readings
SCREEN = "calibration"


def calibrated(signal: FloatArray, gain: float, bias: float) -> FloatArray:
    """The signal seen through a transducer of the given gain and offset."""
    return gain * signal + bias


def parameters(signal: str, *, unit: str, span: float, dt_s: float) -> tuple[EffectParam, ...]:
    """The gain (``gain:<signal>``) and offset (``bias:<signal>``, in ``unit``) of one compared
    signal whose measured range is ``span``."""
    gain = Span(null=1.0, low=0.5, high=2.0, probes=(1.01,), tolerance=0.01)
    bias = Span(null=0.0, low=-span, high=span, probes=(0.01 * span,), tolerance=0.01 * span)
    return (
        param(role="GAIN", name=f"gain:{signal}", unit="1", span=gain),
        param(role="BIAS", name=f"bias:{signal}", unit=unit, span=bias),
    )
