"""The data the diagnosis fits on and judges on: the held-out split, the fit windows, and the gap
on them.

- split: held-out data is the last run when there are several, else the later ``fraction`` of the
  only run; no fit ever sees it;
- fit windows: stretches of the fit data where a model's gap is largest, plus stretches spread
  evenly over it, up to a budget of seconds (a fit then simulates seconds, not minutes);
- gap scale: each signal's gap on the windows, the relative weight the fits give it.

All gaps are NRMSE (``metrics``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from hil_plant.gap.data import MeasuredRun
from hil_plant.gap.evaluate import Evaluator, Segment, Window
from hil_plant.gap.metrics import noise_floor, nrmse, signal_range
from hil_plant.models.base import FloatArray

#: The least gap scale of an integrator's reading, as a share of the largest (``set_gap_scale``).
INTEGRATOR_SCALE_SHARE = 0.25


def split(runs: Sequence[MeasuredRun], fraction: float) -> tuple[list[Segment], list[Segment], str]:
    """(fit segments, held-out segments, description)."""
    if len(runs) >= 2:
        fit_segments = [Segment(r, 0, run.n) for r, run in enumerate(runs[:-1])]
        last = len(runs) - 1
        return fit_segments, [Segment(last, 0, runs[last].n)], f"run {runs[last].path} (not used in any fit)"
    n = runs[0].n
    cut = round((1.0 - fraction) * n)
    t_cut = float(runs[0].time_s[cut])
    return (
        [Segment(0, 0, cut)],
        [Segment(0, cut, n)],
        f"the later {100 * fraction:g} % of {runs[0].path} (t >= {t_cut:.3f} s, not used in any fit)",
    )


def choose_windows(
    runs: Sequence[MeasuredRun],
    segments: Sequence[Segment],
    energy: Sequence[FloatArray],
    budget_s: float,
    window_s: float,
    warmup_s: float,
) -> list[Window]:
    """Fit windows (module docstring): half by gap energy, half spread evenly."""
    dt = runs[segments[0].run].dt_s
    total_s = sum(g.stop - g.start for g in segments) * dt
    warm = round(warmup_s / dt)
    if total_s <= 1.2 * budget_s:
        return [Window(g.run, g.start, g.stop, max(0, g.start - warm)) for g in segments]
    length = max(round(window_s / dt), 10)
    chunks: list[tuple[int, int, int, float]] = []
    for g in segments:
        for a in range(g.start, g.stop - length // 2, length):
            b = min(a + length, g.stop)
            chunks.append((g.run, a, b, float(np.sum(energy[g.run][a:b]))))
    n_pick = max(1, min(len(chunks), math.floor(budget_s / window_s)))
    by_energy = sorted(range(len(chunks)), key=lambda i: -chunks[i][3])[: (n_pick + 1) // 2]
    rest = [i for i in range(len(chunks)) if i not in by_energy]
    n_spread = n_pick - len(by_energy)
    spread = (
        [rest[round(k * (len(rest) - 1) / max(n_spread - 1, 1))] for k in range(n_spread)] if rest else []
    )
    picked = sorted(set(by_energy) | set(spread))
    windows: list[Window] = []
    for i in picked:
        run, a, b, _ = chunks[i]
        if windows and windows[-1].run == run and windows[-1].stop == a:
            last = windows[-1]
            windows[-1] = Window(run, last.start, b, last.warm)
        else:
            windows.append(Window(run, a, b, max(0, a - warm)))
    return windows


def gap_energy(
    runs: Sequence[MeasuredRun], readings: Sequence[dict[str, FloatArray]], signals: Sequence[str]
) -> list[FloatArray]:
    """Per sample, the sum over signals of the squared range-normalised residual."""
    found = []
    for run, model in zip(runs, readings, strict=True):
        e = np.zeros(run.n)
        for s in signals:
            d = (run.readings[s] - model[s]) / signal_range(run.readings[s], s)
            e += np.where(np.isfinite(d), d * d, 0.0)
        found.append(e)
    return found


def segment_gaps(
    runs: Sequence[MeasuredRun],
    readings: Sequence[dict[str, FloatArray]],
    segments: Sequence[Segment],
    signals: Sequence[str],
) -> dict[str, float]:
    """Each signal's NRMSE over the segments taken together (infinite where the model diverged)."""
    gaps = {}
    for s in signals:
        measured = np.concatenate([runs[g.run].readings[s][g.start : g.stop] for g in segments])
        model = np.concatenate([readings[g.run][s][g.start : g.stop] for g in segments])
        gaps[s] = nrmse(measured, model, name=s) if np.all(np.isfinite(model)) else math.inf
    return gaps


def set_gap_scale(
    evaluator: Evaluator,
    runs: Sequence[MeasuredRun],
    readings: Sequence[dict[str, FloatArray]],
    windows: Sequence[Window],
    signals: Sequence[str],
) -> None:
    """Each signal's gap on the windows (at least twice its noise floor): the fits' relative weights.

    A reading of an integrator (``Evaluator.integrator_readings``: a cylinder's position) has a
    scale of at least ``INTEGRATOR_SCALE_SHARE`` of the largest one. Its error is the integral of
    the speed error, which the speed reading charges already, and a position that the model tracks
    well has a gap far smaller than a pressure's: weighed by that gap alone, one slip that a
    candidate places differently would outweigh every pressure, and a friction effect that follows
    the rig's stick-slip would cost more than none."""
    for s in signals:
        measured = np.concatenate([runs[w.run].readings[s][w.start : w.stop] for w in windows])
        model = np.concatenate([readings[w.run][s][w.start : w.stop] for w in windows])
        window_gap = nrmse(measured, model, name=s) if np.all(np.isfinite(model)) else 1.0
        evaluator.gap_scale[s] = max(window_gap, 2.0 * noise_floor(measured, name=s), 1e-4)
    largest = max((evaluator.gap_scale[s] for s in signals), default=0.0)
    for s in evaluator.integrator_readings():
        evaluator.gap_scale[s] = max(evaluator.gap_scale[s], INTEGRATOR_SCALE_SHARE * largest)
