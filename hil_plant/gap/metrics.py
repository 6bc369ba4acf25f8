"""Gap metrics: NRMSE, the measurement noise floor, and the combined gap over several signals.

Definitions (per signal s, over the samples k of a segment)::

    span_s   = max(max_k y_meas - min_k y_meas, LEVEL_SHARE * max_k |y_meas|)   (range alone: positions)
    NRMSE_s  = sqrt(mean_k (y_meas - y_model)^2) / span_s
    floor_s  = sigma_noise / span_s
    sigma_noise = std(second difference of y_meas) / sqrt(6)
    gap      = sqrt(mean_s NRMSE_s^2)                         the combined gap used for ranking
    excess_s = sqrt(max(NRMSE_s^2 - floor_s^2, 0))           the part of the gap above the noise

The range normalisation is the one the real-data checks of the MTS press use, so that their figures
and the diagnosis's can be compared. The noise estimate assumes white measurement noise on
a signal that is smooth at the sampling rate: the second difference of a smooth signal is tiny, that
of white noise has variance 6 sigma^2. Quantisation adds its q^2/12 automatically.

The span has a floor at ``LEVEL_SHARE`` of the reading's level: a reading that barely moves (a supply
on its relief valve, 0.5 bar wide at 60 bar; a pressure a regulator holds) would otherwise turn a few
millibar, a sixth of its transducer's noise, into a 1 % gap, and its noise floor into most of its
NRMSE, where the excess sqrt(NRMSE^2 - floor^2) is decided by a percent of error in the noise
estimate. Every reading that moves by more than 5 % of its level keeps its own range.

A position (a reading whose name ends in a length or an angle, ``position_mm``) has no level: its
zero is where the transducer was mounted, not a physical zero, so a piston held at 150 mm and moving
by 3 mm is scored against its 3 mm. A pressure, a speed, a force or a current keeps the floor.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from hil_plant.models.base import FloatArray

#: the least span of a reading, as a share of its largest magnitude (module docstring)
LEVEL_SHARE = 0.05
#: the units a position's name ends in (module docstring): its range alone is its span
POSITION_UNITS = ("_m", "_mm", "_um", "_rad", "_deg")


def has_level(name: str) -> bool:
    """Whether a reading's zero is physical (a pressure, a speed), so its level floors its span; an
    unnamed reading is taken to have one."""
    return not name.endswith(POSITION_UNITS)


def signal_range(measured: FloatArray, name: str = "") -> float:
    """The span a gap is normalised by: max - min of the reading ``name``, and at least ``LEVEL_SHARE``
    of its largest magnitude where its zero is physical (module docstring); a signal constant at
    zero gets 1 so it cannot divide by zero."""
    if not measured.size:
        return 1.0
    span = float(np.max(measured) - np.min(measured))
    if has_level(name):
        span = max(span, LEVEL_SHARE * float(np.max(np.abs(measured))))
    return span if span > 0.0 else 1.0


def nrmse(measured: FloatArray, model: FloatArray, span: float | None = None, name: str = "") -> float:
    """RMS error over the span of the reading ``name`` (module docstring); nan for an empty segment."""
    if measured.size == 0:
        return math.nan
    scale = signal_range(measured, name) if span is None else span
    return float(np.sqrt(np.mean((measured - model) ** 2)) / scale)


def noise_sigma(measured: FloatArray) -> float:
    """White-noise standard deviation estimated from the second difference (module docstring)."""
    if measured.size < 5:
        return 0.0
    second = np.diff(measured, 2)
    # median absolute deviation: a few steps or spikes in the signal must not inflate the estimate
    mad = float(np.median(np.abs(second - np.median(second))))
    return 1.4826 * mad / math.sqrt(6.0)


def noise_floor(measured: FloatArray, span: float | None = None, name: str = "") -> float:
    """The NRMSE that noise alone leaves between a perfect model and the reading ``name``."""
    scale = signal_range(measured, name) if span is None else span
    return noise_sigma(measured) / scale


def combined_gap(per_signal: Mapping[str, float]) -> float:
    """sqrt of the mean squared NRMSE over the signals (the ranking's single number)."""
    values = [v for v in per_signal.values() if math.isfinite(v)]
    if not values:
        return math.nan
    return math.sqrt(sum(v * v for v in values) / len(values))


def excess(gap: float, floor: float) -> float:
    """The part of a gap above the noise floor."""
    return math.sqrt(max(gap * gap - floor * floor, 0.0))


def shrink_pct(before: float, after: float) -> float:
    """Share of a gap closed, in percent (negative when the change made it worse)."""
    if not math.isfinite(before) or before <= 0.0:
        return 0.0
    return 100.0 * (before - after) / before
