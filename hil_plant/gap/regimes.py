"""Operating regimes tagged from the measured signals (never from the model, which is on trial).

Regimes (a sample may carry several)::

    low_speed   |v| < f_low * v_98,  v_98 the 98th percentile of |v| over the run
    reversal    within t_rev = 30 ms of a change of sign of v that goes beyond +-f_low v_98 on both
                sides, and within a quarter of the time to the neighbouring reversals (flow or
                motion reversal: where dead bands, stiction and hysteresis show)
    transient   within settle_s after a step of a command or load input (a jump of more than 5 %
                of the input's range within 5 ms, and five times what it changes in the 5 ms before
                and after: a fast sine, or a command the logger holds for a few samples, is not)
    saturation  a command at its limit, or a pressure at supply or tank (the plant's RegimeSpec)
    steady      none of the above and |v'| < 0.5 v_98 per second: the drive is running steadily
    dynamic     none of the above: moving, not at rest, not settling after a step

The first four overlap (a reversal passes through low speed; a step can drive a command to its
limit), so their time shares add up to more than 100 %. ``exclusive_regimes`` gives each sample one
regime, the first it carries in ``PARTITION_ORDER`` (the most specific first): a partition whose
shares add up to 100 %.

v is the measured speed (hst: ``speed_rad_s``), or the derivative of the measured position
(a Savitzky-Golay cubic over 51 samples, the smoothing the MTS data checks use). It is smoothed
over 5 ms before the tags so that sensor noise does not flicker them.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.signal import savgol_filter

from hil_plant.gap.data import MeasuredRun
from hil_plant.gap.plants import RegimeSpec
from hil_plant.models.base import FloatArray

REGIMES: tuple[str, ...] = ("low_speed", "reversal", "transient", "saturation", "steady", "dynamic")
#: precedence of the exclusive partition: a limit hit, then a step's settling, then a reversal, then
#: low speed; steady and dynamic never overlap the others
PARTITION_ORDER: tuple[str, ...] = ("saturation", "transient", "reversal", "low_speed", "steady", "dynamic")
BoolArray = NDArray[np.bool_]
REVERSAL_S = 0.03
STEP_FRACTION = 0.05


def measured_speed(run: MeasuredRun, spec: RegimeSpec) -> FloatArray:
    """The speed the regimes are tagged from (module docstring)."""
    if spec.speed_signal and spec.speed_signal in run.readings:
        speed = run.readings[spec.speed_signal]
    elif spec.position_signal and spec.position_signal in run.readings:
        window = min(51, run.n - (1 - run.n % 2))
        speed = savgol_filter(run.readings[spec.position_signal], window, 3, deriv=1, delta=run.dt_s)
    else:
        return np.zeros(run.n)
    width = max(1, round(0.005 / run.dt_s))
    return np.convolve(speed, np.ones(width) / width, mode="same")


def _dilate(mask: BoolArray, before: int, after: int) -> BoolArray:
    """Mark every sample within [k - before, k + after] of a marked sample k."""
    if not np.any(mask):
        return mask
    marks = np.flatnonzero(mask)
    out = np.zeros_like(mask)
    starts = np.clip(marks - before, 0, mask.size)
    stops = np.clip(marks + after + 1, 0, mask.size)
    change = np.zeros(mask.size + 1, dtype=np.int64)
    np.add.at(change, starts, 1)
    np.add.at(change, stops, -1)
    out = np.cumsum(change[:-1]) > 0
    return out


def tag_regimes(run: MeasuredRun, spec: RegimeSpec) -> dict[str, BoolArray]:
    """One boolean mask per regime (module docstring)."""
    n = run.n
    speed = measured_speed(run, spec)
    v98 = float(np.percentile(np.abs(speed), 98)) or 1.0
    threshold = spec.low_speed_fraction * v98
    low = np.abs(speed) < threshold

    # reversal: sign changes between excursions beyond the threshold, with hysteresis
    state = np.zeros(n, dtype=np.int8)
    state[speed > threshold] = 1
    state[speed < -threshold] = -1
    crossings = np.zeros(n, dtype=bool)
    last_sign = 0
    last_index = 0
    for k in np.flatnonzero(state).tolist():
        sign = int(state[k])
        if last_sign and sign != last_sign:
            crossings[(last_index + k) // 2] = True
        last_sign = sign
        last_index = k
    reach = max(1, round(REVERSAL_S / run.dt_s))
    reversal = np.zeros(n, dtype=bool)
    marks: list[int] = np.flatnonzero(crossings).tolist()
    for i, k in enumerate(marks):
        # within 30 ms of the reversal, but no more than a quarter of the way to the next one, so a
        # fast oscillation is not all "reversal"
        before = k - marks[i - 1] if i > 0 else reach * 4
        after = marks[i + 1] - k if i + 1 < len(marks) else reach * 4
        half = max(1, min(reach, before // 4, after // 4))
        reversal[max(0, k - half) : k + half + 1] = True

    steps = np.zeros(n, dtype=bool)
    for name in spec.command_inputs:
        values = run.inputs.get(name)
        if values is None or name in run.defaulted_inputs:
            continue
        span = float(np.ptp(values))
        if span <= 0.0:
            continue
        # change over 5 ms: a logger that holds the command for a few samples makes every update a
        # jump; a step is a change far larger than over the 5 ms before and after it
        w = max(1, round(0.005 / run.dt_s))
        if values.size <= 3 * w:
            continue
        change = np.zeros(values.size)
        change[: values.size - w] = np.abs(values[w:] - values[:-w])
        change_before = np.concatenate([np.zeros(w), change[:-w]])
        change_after = np.concatenate([change[w:], np.zeros(w)])
        jumps = (change > STEP_FRACTION * span) & (change > 5.0 * np.maximum(change_before, change_after))
        # mark the step where the 5 ms change peaks
        peaks = jumps & (change >= np.roll(change, 1)) & (change >= np.roll(change, -1))
        steps |= np.roll(peaks, w // 2)
    transient = _dilate(steps, 0, max(1, round(spec.settle_s / run.dt_s)))

    saturation = np.zeros(n, dtype=bool)
    for name, low_limit, high_limit in spec.saturation:
        values = run.readings.get(name, run.inputs.get(name))
        if values is None:
            continue
        saturation |= (values < low_limit) | (values > high_limit)

    rate = np.gradient(speed, run.dt_s)
    special = low | reversal | transient | saturation
    steady = ~special & (np.abs(rate) < 0.5 * v98)
    dynamic = ~special & ~steady
    return {
        "low_speed": low,
        "reversal": reversal,
        "transient": transient,
        "saturation": saturation,
        "steady": steady,
        "dynamic": dynamic,
    }


def exclusive_regimes(tags: dict[str, BoolArray]) -> dict[str, BoolArray]:
    """The regimes as a partition: each sample in the first regime of ``PARTITION_ORDER`` it carries."""
    taken: BoolArray | None = None
    found: dict[str, BoolArray] = {}
    for regime in PARTITION_ORDER:
        mask = tags[regime] if taken is None else tags[regime] & ~taken
        found[regime] = mask
        taken = mask.copy() if taken is None else taken | mask
    return {regime: found[regime] for regime in REGIMES}


def intervals(mask: BoolArray) -> list[tuple[int, int]]:
    """Contiguous runs of True as (start, stop) sample index pairs."""
    if not np.any(mask):
        return []
    padded = np.concatenate([[False], mask, [False]])
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]
