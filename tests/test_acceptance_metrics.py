"""Response metrics against known answers: analytic first- and second-order step responses.

The metric functions read a 1 ms sampled record, as the plant loop gives; the analytic rise time,
overshoot and settling time (solved to machine precision on the closed-form response) must come
out within 1 %.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from scipy.optimize import brentq

from hil_plant.acceptance.metrics import (
    disturbance_metrics,
    first_time,
    integral_errors,
    response_metrics,
)

FRAME_S = 1.0e-3


def first_order(t: np.ndarray, tau_s: float) -> np.ndarray:
    return 1.0 - np.exp(-t / tau_s)


def second_order(t: np.ndarray | float, zeta: float, wn: float) -> np.ndarray:
    wd = wn * math.sqrt(1.0 - zeta**2)
    phi = math.acos(zeta)
    t = np.asarray(t, dtype=np.float64)
    return 1.0 - np.exp(-zeta * wn * t) / math.sqrt(1.0 - zeta**2) * np.sin(wd * t + phi)


def last_band_exit(fn: Callable[[Any], np.ndarray], band: float, t_end: float) -> float:
    """The last instant |fn(t) - 1| = band, found on a fine grid and refined by brentq."""
    grid = np.linspace(0.0, t_end, 200_001)
    outside = np.nonzero(np.abs(fn(grid) - 1.0) > band)[0]
    k = int(outside[-1])
    return float(brentq(lambda t: abs(float(fn(t)) - 1.0) - band, grid[k], grid[k + 1], xtol=1e-14))


@pytest.mark.parametrize("tau_s", [0.02, 0.05, 0.2])
@pytest.mark.parametrize("band_pct", [2.0, 5.0])
def test_first_order_rise_and_settling(tau_s: float, band_pct: float) -> None:
    step_at = 0.1
    t = np.arange(0.0, step_at + 12 * tau_s, FRAME_S)
    y = 3.0 + 4.0 * np.where(t >= step_at, first_order(np.maximum(t - step_at, 0.0), tau_s), 0.0)
    m = response_metrics(t, y, step_at, target=7.0, band_pct=band_pct)
    assert m.rise_time_s == pytest.approx(tau_s * math.log(9.0), rel=0.01)
    assert m.settling_time_s == pytest.approx(tau_s * math.log(100.0 / band_pct), rel=0.01)
    assert m.overshoot_pct == 0.0
    assert m.initial == pytest.approx(3.0)


@pytest.mark.parametrize(("zeta", "wn"), [(0.2, 40.0), (0.4, 25.0), (0.6, 60.0)])
@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_second_order_overshoot_rise_and_settling(zeta: float, wn: float, direction: float) -> None:
    t_end = 10.0 / (zeta * wn)
    t = np.arange(0.0, t_end, FRAME_S)
    y = 50.0 + direction * 20.0 * second_order(t, zeta, wn)

    def unit(s: float) -> float:
        return float(second_order(s, zeta, wn))

    t_peak = math.pi / (wn * math.sqrt(1.0 - zeta**2))
    t10 = brentq(lambda s: unit(s) - 0.1, 0.0, t_peak, xtol=1e-14)
    t90 = brentq(lambda s: unit(s) - 0.9, 0.0, t_peak, xtol=1e-14)
    expected_overshoot = 100.0 * math.exp(-math.pi * zeta / math.sqrt(1.0 - zeta**2))
    for band_pct in (2.0, 5.0):
        expected_settling = last_band_exit(lambda s: second_order(s, zeta, wn), band_pct / 100.0, t_end)
        m = response_metrics(t, y, 0.0, target=50.0 + direction * 20.0, band_pct=band_pct)
        assert m.settling_time_s == pytest.approx(expected_settling, rel=0.01)
    assert m.overshoot_pct == pytest.approx(expected_overshoot, rel=0.01)
    assert m.rise_time_s == pytest.approx(t90 - t10, rel=0.01)
    assert m.peak_time_s == pytest.approx(t_peak, abs=FRAME_S)


def test_integral_errors_of_a_first_order_step() -> None:
    tau_s, end_s = 0.05, 0.5
    t = np.arange(0.0, end_s + FRAME_S / 2, FRAME_S)
    error = np.exp(-t / tau_s)
    iae, ise = integral_errors(t, error)
    assert iae == pytest.approx(tau_s * (1.0 - math.exp(-end_s / tau_s)), rel=1e-3)
    assert ise == pytest.approx(tau_s / 2.0 * (1.0 - math.exp(-2.0 * end_s / tau_s)), rel=1e-3)
    m = response_metrics(t, 1.0 - error, 0.0, target=1.0, steady_window_s=0.1)
    assert m.iae == pytest.approx(iae)
    assert abs(m.steady_state_error) < 1e-3


def test_undefined_metrics_are_nan() -> None:
    t = np.arange(0.0, 1.0, FRAME_S)
    flat = np.full_like(t, 2.0)
    m = response_metrics(t, flat, 0.2, target=2.0)
    assert math.isnan(m.rise_time_s) and math.isnan(m.settling_time_s)
    # never reaching 90 %: rise time undefined; never settling: settling undefined
    half = np.where(t >= 0.2, 0.5, 0.0)
    m = response_metrics(t, half, 0.2, target=1.0)
    assert math.isnan(m.rise_time_s)
    assert math.isnan(m.settling_time_s)


def test_disturbance_recovery_of_a_decaying_dip() -> None:
    tau_s, band = 0.05, 0.2
    t = np.arange(0.0, 1.0, FRAME_S)
    setpoint = np.full_like(t, 50.0)
    # a dip of 5 units that decays with tau from t = 0.3 s
    dip = np.where(t >= 0.3, 5.0 * np.exp(-np.maximum(t - 0.3, 0.0) / tau_s), 0.0)
    m = disturbance_metrics(t, setpoint - dip, setpoint, 0.3, band)
    assert m.recovery_time_s == pytest.approx(tau_s * math.log(5.0 / band), rel=0.01)
    assert m.max_deviation == pytest.approx(5.0)
    assert m.max_deviation_time_s == pytest.approx(0.0, abs=FRAME_S)


def test_first_time_of_a_condition() -> None:
    t = np.arange(0.0, 1.0, FRAME_S)
    state = np.where(t >= 0.503, 3.0, 1.0)
    assert first_time(t, state == 3.0, 0.5) == pytest.approx(0.003)
    assert math.isnan(first_time(t, state == 4.0, 0.5))
