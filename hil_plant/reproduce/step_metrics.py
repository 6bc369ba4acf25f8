"""Step-response metrics of a sampled response, as the papers' figures are read.

Definitions (``y0`` the value at the step, ``yf`` the final value, ``A = yf - y0`` the step's size;
every time is measured from the instant of the step)::

    start time  ts   first instant with |y - y0| >= 2 % of |A|    (the response leaves its start)
    delay time  td   first instant with (y - y0)/A >= 50 %        (Dasgupta 2006 sec. 5.3.3)
    rise time   tr   t(90 %) - t(10 %), the first crossings of 10 % and 90 % of A
    overshoot        max((y - yf)/A, 0) * 100 %, the largest excursion beyond yf in the step's direction
    settling    ts2  the last instant with |y - yf| > 2 % of |A| (0 when it never leaves the band)

Crossing instants are interpolated linearly between samples, so a 1 ms frame resolves well below a
millisecond. A metric that is undefined (a step of zero size, a level never reached) is NaN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hil_plant.models.base import FloatArray

START_BAND = 0.02
SETTLING_BAND = 0.02


@dataclass(frozen=True)
class StepMetrics:
    """The metrics of one step response (times in s from the step, overshoot in %)."""

    initial: float
    final: float
    start_time_s: float
    delay_time_s: float
    rise_time_s: float
    overshoot_pct: float
    settling_time_s: float
    peak: float


def _first_crossing(time_s: FloatArray, fraction: FloatArray, level: float) -> float:
    """First instant the normalised response reaches ``level`` (rising), interpolated; NaN if never."""
    above = np.nonzero(fraction >= level)[0]
    if above.size == 0:
        return math.nan
    k = int(above[0])
    if k == 0:
        return float(time_s[0])
    f0, f1 = float(fraction[k - 1]), float(fraction[k])
    t0, t1 = float(time_s[k - 1]), float(time_s[k])
    if f1 == f0:
        return t1
    return t0 + (level - f0) / (f1 - f0) * (t1 - t0)


def step_metrics(
    time_s: FloatArray,
    response: FloatArray,
    step_at_s: float,
    final_window_s: float = 0.1,
    final: float | None = None,
) -> StepMetrics:
    """Metrics of the response to a step applied at ``step_at_s``.

    ``final`` defaults to the mean over the last ``final_window_s`` of the record: the record must
    be long enough for the response to have settled there.
    """
    time_s = np.asarray(time_s, dtype=np.float64)
    response = np.asarray(response, dtype=np.float64)
    after = time_s >= step_at_s - 1e-12
    t = time_s[after] - step_at_s
    y = response[after]
    initial = float(y[0])
    if final is None:
        tail = t >= t[-1] - final_window_s
        final = float(np.mean(y[tail]))
    size = final - initial
    if size == 0.0 or not math.isfinite(size):
        nan = math.nan
        return StepMetrics(initial, final, nan, nan, nan, nan, nan, float(np.max(y)))
    # normalised so that 0 is the start and 1 the final value, whatever the step's sign
    fraction = (y - initial) / size
    start = _first_crossing(t, np.abs(fraction), START_BAND)
    delay = _first_crossing(t, fraction, 0.5)
    rise = _first_crossing(t, fraction, 0.9) - _first_crossing(t, fraction, 0.1)
    overshoot = max(float(np.max(fraction)) - 1.0, 0.0) * 100.0
    outside = np.nonzero(np.abs(fraction - 1.0) > SETTLING_BAND)[0]
    if outside.size == 0:
        settling = 0.0
    elif int(outside[-1]) + 1 < t.size:
        settling = float(t[int(outside[-1]) + 1])
    else:
        settling = math.nan  # still outside the band at the end of the record
    peak = float(y[int(np.argmax(fraction))])
    return StepMetrics(initial, final, start, delay, rise, overshoot, settling, peak)
