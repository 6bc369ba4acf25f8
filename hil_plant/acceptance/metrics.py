"""Response metrics of sampled signals: the papers' step readings and the acceptance criteria's.

One metrics module for the project: ``hil-plant reproduce`` reads the papers' figures with
``step_metrics``, and ``hil-plant accept`` judges a controller with ``response_metrics``,
``disturbance_metrics``, ``integral_errors`` and ``first_time``.

Definitions (``y0`` the value at the step, ``yf`` the final value, ``A = yf - y0`` the step's size;
every time is measured from the instant of the step)::

    start time  ts   first instant with |y - y0| >= 2 % of |A|    (the response leaves its start)
    delay time  td   first instant with (y - y0)/A >= 50 %        (Dasgupta 2006 sec. 5.3.3)
    rise time   tr   t(90 %) - t(10 %), the first crossings of 10 % and 90 % of A
    overshoot        max((y - yf)/A, 0) * 100 %, the largest excursion beyond yf in the step's direction
    settling    ts2  the last instant with |y - yf| > 2 % of |A| (0 when it never leaves the band)

Crossing instants are interpolated linearly between samples, so a 1 ms frame resolves well below a
millisecond. A metric that is undefined (a step of zero size, a level never reached) is NaN.

Acceptance metrics (``r`` the setpoint as the controller received it, ``e = r - y``)::

    step response    ``response_metrics``: as above with ``yf`` the target (the new setpoint, not
                     the record's tail) and the band chosen (2 % or 5 % of |A|); the settling
                     instant is interpolated to where the response last enters the band
    steady state     mean of e over the last window of the record (signed, in y's unit)
    IAE, ISE         integral of |e| and of e^2 over the record (trapezoidal), in unit*s, unit^2*s
    recovery time    ``disturbance_metrics``: after a load change or a fault, the last instant
                     with |e| > band (interpolated), 0 if it never leaves; NaN: not back in the band
                     by the end of the record; also the largest |e| (the dip) and when it came
    first time       ``first_time``: the first instant a condition holds (time to safe state)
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


# ------------------------------------------------------------------------------------------------
# acceptance metrics


@dataclass(frozen=True)
class ResponseMetrics:
    """A step response against its target (times in s from the step, overshoot in % of |A|)."""

    initial: float
    target: float
    band_pct: float
    rise_time_s: float
    overshoot_pct: float
    settling_time_s: float
    peak: float
    peak_time_s: float
    steady_state_error: float
    iae: float
    ise: float


@dataclass(frozen=True)
class DisturbanceMetrics:
    """The response to a load change or a fault, against the setpoint (times in s from the event)."""

    band: float
    recovery_time_s: float
    max_deviation: float
    max_deviation_time_s: float
    steady_state_error: float
    iae: float
    ise: float


def _window(time_s: FloatArray, start_s: float, end_s: float | None) -> np.ndarray:
    """The samples from ``start_s`` to ``end_s`` (inclusive; None: to the end)."""
    keep = time_s >= start_s - 1e-12
    if end_s is not None:
        keep &= time_s <= end_s + 1e-12
    return np.nonzero(keep)[0]


def _value_at(time_s: FloatArray, values: FloatArray, at_s: float) -> float:
    return float(np.interp(at_s, time_s, values))


def integral_errors(time_s: FloatArray, error: FloatArray) -> tuple[float, float]:
    """(IAE, ISE) of a sampled error by the trapezoidal rule; (0, 0) for fewer than two samples."""
    t = np.asarray(time_s, dtype=np.float64)
    e = np.asarray(error, dtype=np.float64)
    if t.size < 2:
        return 0.0, 0.0
    dt = np.diff(t)
    a = np.abs(e)
    iae = float(np.sum(0.5 * (a[1:] + a[:-1]) * dt))
    ise = float(np.sum(0.5 * (e[1:] ** 2 + e[:-1] ** 2) * dt))
    return iae, ise


def _last_exit(t: FloatArray, distance: FloatArray, band: float) -> float:
    """The instant the ``distance`` last comes back inside ``band``: 0 if never outside, NaN if it
    is still outside at the end; interpolated between the last sample outside and the next."""
    outside = np.nonzero(distance > band)[0]
    if outside.size == 0:
        return 0.0
    k = int(outside[-1])
    if k + 1 >= t.size:
        return math.nan
    d0, d1 = float(distance[k]), float(distance[k + 1])
    t0, t1 = float(t[k]), float(t[k + 1])
    if d0 == d1:
        return t1
    return t0 + (d0 - band) / (d0 - d1) * (t1 - t0)


def _steady_state_error(t: FloatArray, error: FloatArray, window_s: float) -> float:
    tail = t >= t[-1] - window_s - 1e-12
    return float(np.mean(error[tail]))


def response_metrics(
    time_s: FloatArray,
    response: FloatArray,
    step_at_s: float,
    target: float,
    *,
    end_s: float | None = None,
    setpoint: FloatArray | None = None,
    initial: float | None = None,
    band_pct: float = 2.0,
    steady_window_s: float = 0.1,
) -> ResponseMetrics:
    """Metrics of the response to a setpoint step to ``target`` applied at ``step_at_s``.

    ``initial`` defaults to the response at the step (interpolated); ``setpoint`` (sampled like
    the response, default ``target`` throughout) gives the error of the steady-state, IAE and ISE
    figures; the record is cut to ``[step_at_s, end_s]``.
    """
    time_s = np.asarray(time_s, dtype=np.float64)
    response = np.asarray(response, dtype=np.float64)
    index = _window(time_s, step_at_s, end_s)
    if index.size < 2:
        nan = math.nan
        return ResponseMetrics(nan, target, band_pct, nan, nan, nan, nan, nan, nan, nan, nan)
    t = time_s[index] - step_at_s
    y = response[index]
    y0 = _value_at(time_s, response, step_at_s) if initial is None else float(initial)
    r = np.full_like(y, target) if setpoint is None else np.asarray(setpoint, dtype=np.float64)[index]
    error = r - y
    iae, ise = integral_errors(t, error)
    steady = _steady_state_error(t, error, steady_window_s)
    size = target - y0
    if size == 0.0 or not math.isfinite(size):
        nan = math.nan
        peak_k = int(np.argmax(np.abs(y - target)))
        return ResponseMetrics(y0, target, band_pct, nan, nan, nan, float(y[peak_k]), float(t[peak_k]),
                               steady, iae, ise)  # fmt: skip
    fraction = (y - y0) / size
    rise = _first_crossing(t, fraction, 0.9) - _first_crossing(t, fraction, 0.1)
    peak_k = int(np.argmax(fraction))
    overshoot = max(float(fraction[peak_k]) - 1.0, 0.0) * 100.0
    settling = _last_exit(t, np.abs(fraction - 1.0), band_pct / 100.0)
    return ResponseMetrics(
        y0, target, band_pct, rise, overshoot, settling, float(y[peak_k]), float(t[peak_k]), steady, iae, ise
    )


def disturbance_metrics(
    time_s: FloatArray,
    response: FloatArray,
    setpoint: FloatArray,
    event_at_s: float,
    band: float,
    *,
    end_s: float | None = None,
    steady_window_s: float = 0.1,
) -> DisturbanceMetrics:
    """The response to a disturbance at ``event_at_s`` (a load change, the end of a fault): how far
    it strays from the setpoint and when it is back within ``band`` (in the response's unit)."""
    time_s = np.asarray(time_s, dtype=np.float64)
    response = np.asarray(response, dtype=np.float64)
    index = _window(time_s, event_at_s, end_s)
    if index.size < 2:
        nan = math.nan
        return DisturbanceMetrics(band, nan, nan, nan, nan, nan, nan)
    t = time_s[index] - event_at_s
    error = np.asarray(setpoint, dtype=np.float64)[index] - response[index]
    distance = np.abs(error)
    worst = int(np.argmax(distance))
    iae, ise = integral_errors(t, error)
    return DisturbanceMetrics(
        band,
        _last_exit(t, distance, band),
        float(distance[worst]),
        float(t[worst]),
        _steady_state_error(t, error, steady_window_s),
        iae,
        ise,
    )


def first_time(time_s: FloatArray, condition: np.ndarray, after_s: float) -> float:
    """Seconds from ``after_s`` to the first sample at or after it where ``condition`` holds; NaN
    if it never does."""
    time_s = np.asarray(time_s, dtype=np.float64)
    hits = np.nonzero(np.asarray(condition, dtype=bool) & (time_s >= after_s - 1e-12))[0]
    if hits.size == 0:
        return math.nan
    return float(time_s[int(hits[0])] - after_s)
