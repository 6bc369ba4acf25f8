"""``sensor_delay``: a transport delay between the plant and the recorded reading.

    y_meas(t) = y(t - tau_s)          tau_s the delay of signal s, s (linear interpolation)

It acts on the readings, not the plant: the diagnosis applies it after the simulation
(``hil_plant.gap.evaluate``), so fitting it costs no simulation. One delay per compared signal,
0..50 ms, probed at 2 ms; below a quarter of a sample it is no delay (its tolerance). Null: tau_s = 0.

How a real reading's delay differs from the form, and what covers it:

- a transport delay (a bus's latency, a logger's sample and hold): tau_s per signal.
- left out: a first-order lag (a transducer's or an amplifier's filter) beside the delay: up to
  its corner it shifts the phase as a delay of its time constant does (phase omega tau either way),
  and the logs' steps and sweeps carry little above it; telling the two apart needs a filter in
  the readings' evaluation (``hil_plant.gap.evaluate``) and a screen of its own, left for a case
  whose readings show the lag's rounding.
- left out: jitter in the delay: noise, not a deterministic effect.
"""

from __future__ import annotations

import numpy as np

from hil_plant.effects.spec import Effect
from hil_plant.models.base import FloatArray
from hil_plant.models.compose import EffectParam, Span, param

__all__ = ["EFFECT", "SCREEN", "delayed", "parameters"]

EFFECT = Effect(
    id="sensor_delay",
    description="transport delay between the plant and the recorded reading",
    acts_on="readings",
)

#: the diagnosis screens it on a grid of delays per signal, no simulation
SCREEN = "delay"


def delayed(signal: FloatArray, delay_s: float, dt_s: float) -> FloatArray:
    """The signal seen through a transport delay, linear interpolation.

    The first samples, for which the delayed value lies before the record, repeat the first value.
    """
    if delay_s <= 0.0:
        return signal
    shift = delay_s / dt_s
    index = np.arange(signal.size, dtype=np.float64) - shift
    return np.interp(index, np.arange(signal.size, dtype=np.float64), signal)


def parameters(signal: str, *, unit: str, span: float, dt_s: float) -> tuple[EffectParam, ...]:
    """The delay of one compared signal (``delay:<signal>``), for a log sampled every ``dt_s``."""
    delay = Span(null=0.0, low=0.0, high=0.05, probes=(0.002,), tolerance=0.25 * dt_s)
    return (param(role="DELAY", name=f"delay:{signal}", unit="s", span=delay),)
