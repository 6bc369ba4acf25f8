"""What a failing response shows, in the words a control engineer uses: the symptom line an
acceptance report opens with, before its list of failed criteria.

Each step of the plan is read on its own window of the recording, with ``y`` the controlled
signal, ``r`` the setpoint the bench sent and ``u`` the command the controller sent (the rig's
first input). The tail is the second half of the step's longest stretch at a constant setpoint
(of the whole step where the setpoint moves throughout: a ramp), where a stable loop has settled::

    oscillation   the tail of y - r, less its linear trend, crosses its mean at least 4 times
                  (two periods) with a half peak-to-peak amplitude A above the noise scale s: f is
                  the largest peak of its spectrum, A = (P98 - P2) / 2 of the detrended tail
    unstable      an oscillation whose amplitude grows: A over the tail's last half > 1.5 A over
                  its first half, or a response that is not finite
    saturation    u sits on the step's extreme value (within 0.5 % of the command's span in the
                  run) for runs of at least 5 frames, together 10 % of the step or more: the
                  controller asks for more than the actuator gives, and its loop is open there
    offset        no oscillation, and the mean of r - y over the last fifth of the step is above s
    sluggish      no oscillation, no offset, and a rise or settling criterion of the step failed:
                  the loop is too slow for the plan, not wrong

    s = max(1 % of max |r| over the run, 1e-9) in the signal's unit

Nothing here judges the controller: the criteria do that. The symptoms say why the rows failed,
so that a person reads "a limit cycle at 12 Hz" where the table shows 24 failures.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from hil_plant.acceptance.plan import signal_unit

if TYPE_CHECKING:
    from hil_plant.acceptance.runner import PlanResult, StepResult

__all__ = ["StepSymptoms", "Symptom", "response_symptoms", "symptom_line"]

#: criteria whose failure on a step without oscillation or offset reads as a slow loop
_SLOWNESS = ("rise_time_s", "settling_time_s")
#: frames in a row at the command's extreme before it counts as saturated
_RAIL_FRAMES = 5
#: the share of a step's frames at the rail that makes saturation a symptom
_RAIL_SHARE = 0.10


@dataclass(frozen=True)
class Symptom:
    """One symptom of one step: its kind and the figures it is told by."""

    kind: str  # oscillation | unstable | saturation | offset | sluggish
    step_index: int
    frequency_Hz: float = math.nan
    amplitude: float = math.nan  # half peak-to-peak (oscillation) or the mean error (offset)
    share: float = math.nan  # of the step's frames (saturation)


@dataclass(frozen=True)
class StepSymptoms:
    step_index: int
    symptoms: tuple[Symptom, ...]


def _detrended(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    if t.size < 3 or np.ptp(t) == 0.0:
        return y - np.mean(y)
    slope, intercept = np.polyfit(t - t[0], y, 1)
    return np.asarray(y - (slope * (t - t[0]) + intercept))


def _amplitude(x: np.ndarray) -> float:
    return float(np.percentile(x, 98) - np.percentile(x, 2)) / 2.0 if x.size else 0.0


def _settled_tail(t: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The frames to read a cycle from: the second half of the longest stretch of the step with a
    constant setpoint (a square wave's edges excite transients a limit cycle is not), or of the
    whole step where the setpoint never holds (a ramp)."""
    edges = np.flatnonzero(np.abs(np.diff(np.nan_to_num(r))) > 1e-12) + 1
    bounds = np.concatenate(([0], edges, [t.size]))
    lengths = np.diff(bounds)
    k = int(np.argmax(lengths))
    start, stop = int(bounds[k]), int(bounds[k + 1])
    if lengths[k] < max(8, t.size // 5):
        start, stop = 0, t.size
    keep = np.zeros(t.size, dtype=bool)
    keep[start + (stop - start) // 2 : stop] = True
    return keep


def _dominant_frequency(t: np.ndarray, x: np.ndarray) -> float:
    """The frequency of the largest peak of x's spectrum (Hann window, zero-padded 8 times), Hz:
    a limit cycle's wave is rarely a sine, and its mean crossings count its ripple too."""
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    if dt <= 0.0 or x.size < 8:
        return math.nan
    n = 8 * x.size
    spectrum = np.abs(np.fft.rfft(x * np.hanning(x.size), n))
    frequencies = np.fft.rfftfreq(n, dt)
    # a cycle shows at least three periods in the window; slower content is the setpoint's own
    # wave (a square wave's edges) or a drift, not the loop's oscillation
    spectrum[frequencies < 3.0 / (x.size * dt)] = 0.0
    return float(frequencies[int(np.argmax(spectrum))])


def _rail_share(u: np.ndarray, span: float) -> float:
    """The share of frames ``u`` spends on its extreme values in runs of at least _RAIL_FRAMES."""
    if u.size == 0 or span <= 0.0:
        return 0.0
    tolerance = 0.005 * span
    at_rail = (u >= np.max(u) - tolerance) | (u <= np.min(u) + tolerance)
    held = 0
    run = 0
    for flag in at_rail:
        run = run + 1 if flag else 0
        if run == _RAIL_FRAMES:
            held += _RAIL_FRAMES
        elif run > _RAIL_FRAMES:
            held += 1
    return held / u.size


def _step_symptoms(step: StepResult, result: PlanResult, scale: float, command_span: float) -> StepSymptoms:
    trace = result.trace
    plan = result.plan
    keep = (trace.time_s >= step.start_s - 1e-9) & (trace.time_s <= step.end_s + 1e-9)
    t, y = trace.time_s[keep], trace[plan.signal][keep]
    r = trace["setpoint"][keep]
    command = plan.config.model.input_names[0]
    u = trace[command][keep] if command in trace else np.zeros(0)
    found: list[Symptom] = []
    index = step.spec.index
    if t.size < 8:
        return StepSymptoms(index, ())
    if not np.all(np.isfinite(y)):
        return StepSymptoms(index, (Symptom("unstable", index),))
    tail = _settled_tail(t, r)
    # about the setpoint, so that what is left of a setpoint's own motion is not the cycle
    error = np.where(np.isfinite(r), y - r, 0.0)
    detrended = _detrended(t[tail], error[tail])
    crossings = int(np.sum(np.diff(np.signbit(detrended)) != 0))
    amplitude = _amplitude(detrended)
    oscillating = crossings >= 4 and amplitude > scale
    if oscillating:
        frequency = _dominant_frequency(t[tail], detrended)
        half = detrended.size // 2
        growing = _amplitude(detrended[half:]) > 1.5 * _amplitude(detrended[:half])
        found.append(Symptom("unstable" if growing else "oscillation", index, frequency, amplitude))
    share = _rail_share(u, command_span)
    if share >= _RAIL_SHARE:
        found.append(Symptom("saturation", index, share=share))
    if not oscillating:
        last = t >= t[0] + 0.8 * (t[-1] - t[0])
        finite = np.isfinite(r[last])
        mean_error = float(np.mean((r[last] - y[last])[finite])) if np.any(finite) else math.nan
        if math.isfinite(mean_error) and abs(mean_error) > scale:
            found.append(Symptom("offset", index, amplitude=mean_error))
        elif any(c.failed and c.name in _SLOWNESS for c in step.criteria):
            found.append(Symptom("sluggish", index))
    return StepSymptoms(index, tuple(found))


def response_symptoms(result: PlanResult) -> list[StepSymptoms]:
    """The symptoms of every step that failed a criterion (module docstring)."""
    trace = result.trace
    setpoint = trace["setpoint"]
    finite = setpoint[np.isfinite(setpoint)]
    scale = max(0.01 * float(np.max(np.abs(finite))) if finite.size else 0.0, 1e-9)
    command = result.plan.config.model.input_names[0]
    u = trace[command] if command in trace else np.zeros(0)
    span = float(np.ptp(u)) if u.size else 0.0
    return [_step_symptoms(step, result, scale, span) for step in result.steps if not step.passed]


def _steps(indices: list[int]) -> str:
    numbers = [str(i + 1) for i in indices]
    return f"step {numbers[0]}" if len(numbers) == 1 else "steps " + ", ".join(numbers)


def _range(values: list[float], fmt: str) -> str:
    low, high = min(values), max(values)
    return format(low, fmt) if format(low, fmt) == format(high, fmt) else f"{low:{fmt}}-{high:{fmt}}"


def symptom_line(result: PlanResult) -> str:
    """One sentence per symptom across the failing steps, or "" where none is found: what the
    report says before its failures (``render_markdown``, ``render_html``)."""
    by_kind: dict[str, list[Symptom]] = {}
    for step in response_symptoms(result):
        for symptom in step.symptoms:
            by_kind.setdefault(symptom.kind, []).append(symptom)
    signal = result.plan.signal
    unit = signal_unit(result.plan.signal)
    command = result.plan.config.model.input_names[0]
    said = []
    for kind in ("unstable", "oscillation", "saturation", "offset", "sluggish"):
        found = by_kind.get(kind)
        if not found:
            continue
        where = _steps([s.step_index for s in found])
        if kind in ("oscillation", "unstable"):
            frequency = _range(
                [s.frequency_Hz for s in found if math.isfinite(s.frequency_Hz)] or [math.nan], ".3g"
            )
            amplitude = _range([s.amplitude for s in found], ".3g")
            what = "a limit cycle" if kind == "oscillation" else "growing: the loop is unstable"
            said.append(
                f"{signal} oscillates at {frequency} Hz, +-{amplitude} {unit} about the setpoint ({what}) "
                f"in {where}"
            )
        elif kind == "saturation":
            share = _range([100.0 * s.share for s in found], ".0f")
            said.append(f"{command} is held at its limit {share} % of the time in {where}")
        elif kind == "offset":
            error = _range([s.amplitude for s in found], ".3g")
            said.append(f"{signal} settles {error} {unit} off the setpoint in {where}")
        else:
            said.append(f"{signal} is too slow for the plan's rise or settling limits in {where}")
    return "; ".join(said) + "." if said else ""
