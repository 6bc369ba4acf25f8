"""How a model value is judged against a paper's statement, and how numbers are written in rows.

The rules are fixed before any run and are the same for every row of a kind:

- a value the paper gives as a range (rise time 50-100 ms) agrees when it lies inside; ``partly``
  when it lies within a factor ``PARTLY_FACTOR`` of the range's ends;
- a value the paper gives as a number agrees within a relative tolerance stated with the row;
- a trend (``lower Ripl -> lower speed``) agrees when every step of the sweep moves the stated way by
  more than a small dead zone, so that numerical noise on a flat response never counts as a trend.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

from hil_plant.reproduce.results import Agreement

PARTLY_FACTOR = 1.5


def in_range(value: float, low: float, high: float) -> Agreement:
    """``yes`` inside [low, high], ``partly`` within PARTLY_FACTOR of it, else ``no``."""
    if not math.isfinite(value):
        return "no"
    if low <= value <= high:
        return "yes"
    if low / PARTLY_FACTOR <= value <= high * PARTLY_FACTOR:
        return "partly"
    return "no"


def near(value: float, target: float, tolerance: float, partly_tolerance: float) -> Agreement:
    """``yes`` within ``tolerance`` (relative), ``partly`` within ``partly_tolerance``, else ``no``."""
    if not math.isfinite(value):
        return "no"
    error = abs(value - target) / abs(target)
    if error <= tolerance:
        return "yes"
    if error <= partly_tolerance:
        return "partly"
    return "no"


def monotonic(values: Sequence[float], increasing: bool, dead_zone: float) -> bool:
    """Every consecutive step moves the stated way by more than ``dead_zone`` (absolute)."""
    steps = [b - a for a, b in itertools.pairwise(values)]
    if not steps or not all(math.isfinite(s) for s in steps):
        return False
    if increasing:
        return all(s > dead_zone for s in steps)
    return all(s < -dead_zone for s in steps)


def trend_agreement(values: Sequence[float], increasing: bool, dead_zone: float) -> Agreement:
    """``yes`` for a monotonic sweep; ``partly`` when only the end points move the stated way."""
    if monotonic(values, increasing, dead_zone):
        return "yes"
    if len(values) > 2 and monotonic([values[0], values[-1]], increasing, dead_zone):
        return "partly"
    return "no"


def fmt(value: float, digits: int = 3) -> str:
    """A number in the rows' style: ``digits`` significant figures, no exponent for everyday sizes."""
    if not math.isfinite(value):
        return "n/a"
    if value == 0.0:
        return "0"
    magnitude = abs(value)
    if 1e-3 <= magnitude < 1e5:
        decimals = max(digits - 1 - math.floor(math.log10(magnitude)), 0)
        return f"{value:.{decimals}f}"
    return f"{value:.{digits - 1}e}"


def fmt_ms(time_s: float) -> str:
    return "n/a" if not math.isfinite(time_s) else f"{time_s * 1e3:.1f} ms"


def fmt_pct(value: float) -> str:
    """A percentage with one decimal: overshoots below 0.05 % read as 0.0 %, which they are."""
    return "n/a" if not math.isfinite(value) else f"{value:.1f} %"


def fmt_pct_list(values: Sequence[float]) -> str:
    return " / ".join(f"{v:.1f}" for v in values) + " %"


def fmt_list(values: Sequence[float], unit: str, digits: int = 3) -> str:
    return " / ".join(fmt(v, digits) for v in values) + (f" {unit}" if unit else "")
