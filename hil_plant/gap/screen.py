"""The screen: how much of the gap could each candidate effect explain, at the cost of a few
simulations per effect, before any non-linear fit.

Linearised sensitivity screening. With r_0 the weighted residual on the screen windows at the
re-fitted nominal parameters and N the matrix of its sensitivities to the nominal parameters (one
simulation per parameter), each effect e is probed at a few magnitudes m (one simulation each) and
scored by what is left of r_0 after the best linear correction::

    d_m     = r_0 - r(m)                      the change the effect makes at magnitude m
    left_e  = min over m of  min( |(I - P[N]) r(m)|^2,  |(I - P[N, d_m]) r_0|^2 )
    explained_e = (|(I - P[N]) r_0|^2 - left_e) / |(I - P[N]) r_0|^2

The share is of what the nominal parameters leave, not of r_0: where the re-fit was refused on the
held-out data (``baseline``), r_0 is the config's gap and holds the rig's drift, which the nominal
directions take on the windows; an effect that removes half of what they leave must not look like
a small share of r_0 (a supply droop whose re-fit moved the supply setting and was refused would be
screened out while it removes most of what the drift leaves).

P[A] is the least-squares projection onto the columns of A. The first form takes the probe as it
is and lets the nominal parameters re-adjust; the second lets the magnitude scale too (the gap's
projection onto the effect's sensitivity direction). Effects whose changes superpose (a ripple's
cosine and sine parts) are scored with all their directions at once. Two effects act on the
readings and need no simulation: a transducer gain and offset (the model's readings and a constant
as directions, per signal) and a delay (a grid of delays per signal).

The drive current ripple's frequency is taken from the lines of the residual's spectrum: a ripple
of a frequency the residual does not show cannot be what is missing. The lines are found on the
windows (Welch) and refined on the longest contiguous record there is, the whole fit data
(``record``): a line's frequency is known to about 1 / (record length), and windows scattered over
a run would add grating lobes 1 / (their separation) apart, between which noise picks (a ripple
0.07 Hz off drifts a full cycle out of phase over a 16 s run and fits to nothing).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.optimize
from scipy.signal import find_peaks, welch

from hil_plant.gap.effects import FitParam, PlantEffect
from hil_plant.gap.evaluate import Evaluator, Window
from hil_plant.gap.regimes import BoolArray
from hil_plant.gap.serialise import json_field
from hil_plant.models.base import FloatArray

DELAY_GRID_S: tuple[float, ...] = (0.0005, 0.001, 0.002, 0.003, 0.005, 0.008, 0.012, 0.02, 0.03, 0.05)


@dataclass
class Candidate:
    """What the screen found for one effect."""

    effect_id: str = field(metadata=json_field(key="effect"))
    explained: float  # share of what the nominal parameters leave of the windows' squared gap that
    # a fit of this effect could remove
    left: float = field(metadata=json_field(omit=True))  # what would be left (sum of NRMSE^2 on the windows)
    start: dict[str, float]  # effect parameter values to start its fit from
    simulations: int = field(default=0, metadata=json_field(omit=True))
    note: str = field(default="", metadata=json_field(omit=True))
    extra: dict[str, float] = field(default_factory=dict, metadata=json_field(omit=True))
    # the effect parameters to fit (empty: all of the effect's)
    only: tuple[str, ...] = field(default=(), metadata=json_field(omit=True))
    # other parameter subsets to fit as well, (only, start): the held-out data picks between them
    variants: list[tuple[tuple[str, ...], dict[str, float]]] = field(
        default_factory=list, metadata=json_field(omit=True)
    )


@dataclass(frozen=True)
class Directions:
    """Sensitivity columns with the bounds of their coefficients: r(c) ~ r0 + columns @ c."""

    columns: FloatArray  # (rows, k)
    low: FloatArray
    high: FloatArray
    # the first len(names) columns are nominal parameters: (name, value, unit, log) to map back
    nominal: tuple[tuple[str, float, float, bool], ...] = ()

    @staticmethod
    def empty(rows: int) -> Directions:
        return Directions(np.zeros((rows, 0)), np.zeros(0), np.zeros(0))

    def plus(self, column: FloatArray, low: float, high: float) -> Directions:
        return Directions(
            np.column_stack([self.columns, column]),
            np.append(self.low, low),
            np.append(self.high, high),
            self.nominal,
        )

    def nominal_values(self, coef: FloatArray) -> dict[str, float]:
        """The nominal parameters the linear correction moved to (a start for the fit)."""
        found = {}
        for (name, value, unit, log), c in zip(self.nominal, coef, strict=False):
            # a log parameter's column is per relative change: exp keeps a large move positive
            found[name] = value * math.exp(float(c)) if log else value + float(c) * unit
        return found


def residual_after(r0: FloatArray, directions: Directions) -> tuple[float, FloatArray]:
    """min |r0 + columns c|^2 over c within its bounds, and the best c (bounded least squares:
    a nominal parameter at its bound cannot absorb more of the gap in the linearised screen)."""
    if directions.columns.shape[1] == 0:
        return float(r0 @ r0), np.zeros(0)
    solution = scipy.optimize.lsq_linear(
        directions.columns, -r0, bounds=(directions.low, directions.high), method="bvls", lsmr_tol="auto"
    )
    left = r0 + directions.columns @ solution.x
    return float(left @ left), np.asarray(solution.x)


def nominal_sensitivity(
    evaluator: Evaluator,
    windows: Sequence[Window],
    weights: Mapping[str, float],
    params: Sequence[FitParam],
    values: Mapping[str, float],
    r0: FloatArray,
) -> Directions:
    """dr/dc for each nominal parameter, c its relative change (log parameters) or its change in
    units of 5 % of its range (linear ones), with the bounds that keep it in its range."""
    found = Directions.empty(r0.size)
    for param in params:
        value = values[param.name]
        unit = value if param.log else max(abs(value), (param.high - param.low) * 0.05)
        trial = dict(values)
        trial[param.name] = value + 0.02 * unit
        column = (evaluator.residual_vector(windows, trial, weights) - r0) / 0.02
        found = found.plus(column, (param.low - value) / unit, (param.high - value) / unit)
        found = dataclasses.replace(found, nominal=(*found.nominal, (param.name, value, unit, param.log)))
    return found


def _signal_rows(evaluator: Evaluator, windows: Sequence[Window]) -> dict[str, BoolArray]:
    """Row masks of the stacked residual for each signal (the order of residual_vector)."""
    total = sum(w.n for w in windows) * len(evaluator.signals)
    masks = {s: np.zeros(total, dtype=bool) for s in evaluator.signals}
    offset = 0
    for window in windows:
        for s in evaluator.signals:
            masks[s][offset : offset + window.n] = True
            offset += window.n
    return masks


def spectral_lines(
    evaluator: Evaluator,
    windows: Sequence[Window],
    values: Mapping[str, float],
    count: int = 3,
    record: Sequence[Window] | None = None,
) -> list[float]:
    """The strongest lines of the residual spectra on the windows, Hz (for ripple frequencies),
    each refined on ``record`` (contiguous stretches; default: the windows)."""
    model = evaluator.window_readings(windows, values)
    dt = evaluator.runs[windows[0].run].dt_s
    fs = 1.0 / dt
    total: FloatArray | None = None
    freq: FloatArray | None = None
    for window, readings in zip(windows, model, strict=True):
        run = evaluator.runs[window.run]
        for s in evaluator.signals:
            e = (run.readings[s][window.start : window.stop] - readings[s]) / evaluator.spans[window.run][s]
            if e.size < 128 or not np.all(np.isfinite(e)):
                continue
            f, p = welch(e - e.mean(), fs=fs, nperseg=min(e.size, 1024))
            if total is None:
                total, freq = p.copy(), f
            elif p.size == total.size:
                total += p
    if total is None or freq is None:
        return []
    mask = freq > 2.0  # below, drift and slow dynamics; a ripple is a line above the command band
    prominence = 0.02 * float(np.max(total[mask])) if np.any(mask) else 0.0
    peaks, _ = find_peaks(total * mask, prominence=prominence)
    ranked = sorted(peaks, key=lambda k: -total[k])[:count]
    step = float(freq[1] - freq[0]) if freq.size > 1 else 1.0
    if record:
        windows, model = record, evaluator.window_readings(record, values)
    return [_refine_line(evaluator, windows, model, float(freq[k]), step) for k in ranked]


def _refine_line(
    evaluator: Evaluator,
    windows: Sequence[Window],
    model: Sequence[dict[str, FloatArray]],
    coarse_hz: float,
    bin_hz: float,
) -> float:
    """The line's frequency to a small fraction of a Welch bin: the maximum over +-1 bin of the
    residual's power at that frequency, phase-coherent over all windows in absolute time (a
    ripple's phase runs on across the gaps between windows, as the model's time state does).

    Each window's sum  sum_k e_k exp(-2 pi i f (t0 + k dt))  is its zero-padded FFT times
    exp(-2 pi i f t0), on a grid of step 1 / (pad dt) <= a tenth of 1 / (the time the windows span):
    a few FFTs instead of a sum over every trial frequency and sample."""
    dt = evaluator.runs[windows[0].run].dt_s
    span_s = max(evaluator.runs[w.run].time_s[w.stop - 1] - evaluator.runs[w.run].time_s[0] for w in windows)
    longest = max(w.n for w in windows)
    pad = 1 << max(math.ceil(math.log2(max(10.0 * float(span_s) / dt, 200.0 / (bin_hz * dt), longest))), 1)
    freq = np.fft.rfftfreq(pad, dt)
    near = np.abs(freq - coarse_hz) <= bin_hz
    trial = freq[near]
    if trial.size == 0:
        return coarse_hz
    power = np.zeros(trial.size)
    for s in evaluator.signals:
        acc = np.zeros(trial.size, dtype=np.complex128)
        for window, readings in zip(windows, model, strict=True):
            run = evaluator.runs[window.run]
            if run.dt_s != dt:
                continue  # another sampling rate: not on this grid
            e = (run.readings[s][window.start : window.stop] - readings[s]) / evaluator.spans[window.run][s]
            if not np.all(np.isfinite(e)):
                continue
            t0 = float(run.time_s[window.start] - run.time_s[0])
            spectrum = np.fft.rfft(e - e.mean(), n=pad)[near]
            acc += np.exp(-2j * np.pi * trial * t0) * spectrum
        power += np.abs(acc) ** 2
    return float(trial[int(np.argmax(power))])


def screen(
    evaluator: Evaluator,
    windows: Sequence[Window],
    nominal: Sequence[FitParam],
    nominal_values: Mapping[str, float],
    effects: Sequence[PlantEffect],
    advance: Callable[[], None] | None = None,
    record: Sequence[Window] | None = None,
    hold_nominal: bool = False,
) -> list[Candidate]:
    """Score every effect (module docstring); sorted, most promising first. ``record``: the
    contiguous fit data, on which spectral lines are refined (default: the windows).
    ``hold_nominal``: the nominal parameters stay where they are (no N), and the shares are of r_0."""
    weights = evaluator.window_weights(windows)
    r0 = evaluator.residual_vector(windows, nominal_values, weights)
    total = float(r0 @ r0) or 1e-300
    if hold_nominal:
        n_cols = Directions.empty(r0.size)
    else:
        n_cols = nominal_sensitivity(evaluator, windows, weights, nominal, nominal_values, r0)
    base_left, _ = residual_after(r0, n_cols)
    lines: list[float] | None = None
    found = []
    for effect in effects:
        # the effect carries how it is screened (PlantEffect.screen): a transducer's calibration
        # and a transport delay act on the readings and are screened without simulating
        if effect.screen == "calibration":
            candidate = _screen_calibration(evaluator, windows, weights, nominal, nominal_values, r0, n_cols)
        elif effect.screen == "delay":
            candidate = _screen_delay(evaluator, windows, weights, nominal_values, r0, n_cols)
        else:
            frequency = [p for p in effect.params if p.unit == "Hz" and not p.magnitude]
            if frequency and lines is None:
                lines = spectral_lines(evaluator, windows, nominal_values, record=record)
            candidate = _screen_plant_effect(
                evaluator, windows, weights, nominal_values, effect, r0, n_cols, lines or []
            )
        candidate.effect_id = effect.effect_id
        candidate.explained = max(base_left - candidate.left, 0.0) / (base_left or total)
        if hold_nominal:
            candidate.note += ", nominal parameters held"
        found.append(candidate)
        if advance is not None:
            advance()
    found.sort(key=lambda c: -c.explained)
    return found


def _points(effect: PlantEffect, lines: Sequence[float]) -> list[list[dict[str, float]]]:
    """Groups of probe points: one group per frequency for ripples; each point a set of values."""
    shapes = {p.name: p.initial() for p in effect.params if not p.magnitude and p.unit != "Hz"}
    magnitudes = [p for p in effect.params if p.magnitude]
    frequency = [p for p in effect.params if p.unit == "Hz" and not p.magnitude]
    if frequency:
        groups = []
        for f in lines:
            groups.append(
                [{**shapes, frequency[0].name: f, m.name: m.probes[0]} for m in magnitudes if m.probes]
            )
        return groups
    if effect.screen == "linear":
        return [[{**shapes, m.name: m.probes[0]} for m in magnitudes if m.probes]]
    # a shape with probes of its own (a Stribeck speed) is probed at each: the change a magnitude
    # makes points another way at each shape, and a probe at the wrong one explains nothing
    points: list[list[dict[str, float]]] = []
    for m in magnitudes:
        own = effect.shapes_of(m.name)  # no frequency among them: that case returned above
        grid: list[dict[str, float]] = [{p.name: p.initial() for p in own}]
        for p in own:
            if p.probes:
                grid = [{**g, p.name: v} for g in grid for v in p.probes]
        points += [[{**g, m.name: probe}] for g in grid for probe in m.probes]
    return points


def _screen_plant_effect(
    evaluator: Evaluator,
    windows: Sequence[Window],
    weights: Mapping[str, float],
    nominal_values: Mapping[str, float],
    effect: PlantEffect,
    r0: FloatArray,
    n_cols: Directions,
    lines: Sequence[float],
) -> Candidate:
    best = Candidate(effect.effect_id, 0.0, math.inf, {}, note="no probe")
    by_magnitude: dict[str, tuple[float, dict[str, float]]] = {}  # best probe of each magnitude
    sims = 0
    by_name = {p.name: p for p in effect.params}
    for group in _points(effect, lines):
        residuals = []
        for point in group:
            r = evaluator.residual_vector(windows, {**nominal_values, **effect.fixed, **point}, weights)
            sims += 1
            residuals.append(r)
        if effect.screen == "linear" or len(group) > 1:
            # superposing directions: r(c) ~ r0 + sum_i c_i (r_i - r0), any sign of c_i
            directions = n_cols
            for r in residuals:
                directions = directions.plus(r - r0, -20.0, 20.0)
            left, coef = residual_after(r0, directions)
            if left < best.left:
                start = {**n_cols.nominal_values(coef), **group[0]}
                for point, c in zip(group, coef[-len(group) :], strict=True):
                    for name, value in point.items():
                        param = by_name[name]
                        if param.magnitude and value != param.null:
                            moved = param.null + float(c) * (value - param.null)
                            start[name] = float(np.clip(moved, param.low, param.high))
                best = Candidate(effect.effect_id, 0.0, left, start, note="superposed directions")
            continue
        point, r = group[0], residuals[0]
        magnitude = next(name for name in point if by_name[name].magnitude)
        as_is, coef_as_is = residual_after(r, n_cols)
        # scaling the probe's change, from null (c = 0) to 20 times the probe, never through null
        scaled, coef = residual_after(r0, n_cols.plus(r - r0, 0.0, 20.0))
        left = min(as_is, scaled)
        if left < by_magnitude.get(magnitude, (math.inf, {}))[0] or left < best.left:
            start = {**n_cols.nominal_values(coef_as_is if as_is <= scaled else coef), **point}
            if scaled < as_is:
                c = max(float(coef[-1]), 0.05)
                for name, value in point.items():
                    param = by_name[name]
                    if param.magnitude:
                        start[name] = float(
                            np.clip(param.null + c * (value - param.null), param.low, param.high)
                        )
            if left < by_magnitude.get(magnitude, (math.inf, {}))[0]:
                by_magnitude[magnitude] = (left, start)
            if left < best.left:
                best = Candidate(effect.effect_id, 0.0, left, start, note=f"probe {point}")
    best.simulations = sims
    # a fit starts where the screen simulated: the magnitudes a probe left out at their null, not at
    # their own probes (a leakage probed on its cross-port conductance started its fit with ten times
    # the null leakage as well, at seven times the nominal cost, and never came back from there)
    nulls = {p.name: p.null for p in effect.params if p.magnitude}
    best.start = {**nulls, **best.start}
    if effect.alternatives and by_magnitude:
        first = min(by_magnitude, key=lambda name: by_magnitude[name][0])
        best.only = (first, *(p.name for p in effect.shapes_of(first)))
        for name, (_, start) in by_magnitude.items():
            if name != first:
                best.variants.append(((name, *(p.name for p in effect.shapes_of(name))), {**nulls, **start}))
    return best


def _largest_gap(evaluator: Evaluator, windows: Sequence[Window], values: Mapping[str, float]) -> str:
    """The signal with the largest NRMSE on the windows at ``values``."""
    model = evaluator.window_readings(windows, values)
    found = {}
    for s in evaluator.signals:
        measured = np.concatenate([evaluator.runs[w.run].readings[s][w.start : w.stop] for w in windows])
        simulated = np.concatenate([m[s] for m in model])
        span = float(np.mean([evaluator.spans[w.run][s] for w in windows]))
        error = measured - simulated
        found[s] = float(np.sqrt(np.mean(error * error))) / span if np.all(np.isfinite(error)) else 0.0
    return max(found, key=lambda s: found[s])


def _screen_calibration(
    evaluator: Evaluator,
    windows: Sequence[Window],
    weights: Mapping[str, float],
    nominal: Sequence[FitParam],
    nominal_values: Mapping[str, float],
    r0: FloatArray,
    n_cols: Directions,
) -> Candidate:
    candidate = _screen_bias_gain(evaluator, windows, weights, nominal_values, r0, n_cols)
    # the re-fit may hide a transducer's calibration error in drift (a supply pressure raised to
    # read a pressure high), and then the fit windows cannot tell that transducer from another: the
    # one with the largest gap before the re-fit is fitted too
    config = {**nominal_values, **{p.name: p.null for p in nominal}}
    first = _largest_gap(evaluator, windows, config)
    only = (f"gain:{first}", f"bias:{first}")
    if candidate.only and only != candidate.only:
        candidate.variants.append((only, {only[0]: 1.0, only[1]: 0.0}))
    return candidate


def _screen_bias_gain(
    evaluator: Evaluator,
    windows: Sequence[Window],
    weights: Mapping[str, float],
    nominal_values: Mapping[str, float],
    r0: FloatArray,
    n_cols: Directions,
) -> Candidate:
    # one transducer is off, not every one: each signal's gain and offset are tried alone and the
    # signal whose calibration explains most is the candidate (an affine correction of every
    # channel would absorb any small model error and explain nothing)
    model = evaluator.window_readings(windows, nominal_values)
    rows = _signal_rows(evaluator, windows)
    stacked = {s: np.concatenate([m[s] for m in model]) for s in evaluator.signals}
    best = Candidate("sensor_bias_gain", 0.0, math.inf, {}, note="no signal")
    for s in evaluator.signals:
        # r = y_meas - (g y + b): a gain change dg moves r by -dg y, an offset db by -db
        gain_col = np.zeros(r0.size)
        bias_col = np.zeros(r0.size)
        gain_col[rows[s]] = -stacked[s] * weights[s]
        bias_col[rows[s]] = -weights[s]
        span = float(np.mean([sp[s] for sp in evaluator.spans]))
        directions = n_cols.plus(gain_col, -0.5, 1.0).plus(bias_col, -span, span)
        left, coef = residual_after(r0, directions)
        if left < best.left:
            start = n_cols.nominal_values(coef)
            start[f"gain:{s}"] = 1.0 + float(coef[-2])
            start[f"bias:{s}"] = float(coef[-1])
            best = Candidate(
                "sensor_bias_gain",
                0.0,
                left,
                start,
                note=f"transducer of {s}",
                only=(f"gain:{s}", f"bias:{s}"),
            )
    return best


def _screen_delay(
    evaluator: Evaluator,
    windows: Sequence[Window],
    weights: Mapping[str, float],
    nominal_values: Mapping[str, float],
    r0: FloatArray,
    n_cols: Directions,
) -> Candidate:
    rows = _signal_rows(evaluator, windows)
    start: dict[str, float] = {}
    combined = r0.copy()
    for s in evaluator.signals:
        best_delay, best_energy = 0.0, float(r0[rows[s]] @ r0[rows[s]])
        for delay in DELAY_GRID_S:
            r = evaluator.residual_vector(windows, {**nominal_values, f"delay:{s}": delay}, weights)
            energy = float(r[rows[s]] @ r[rows[s]])
            if energy < best_energy:
                best_delay, best_energy = delay, energy
                combined[rows[s]] = r[rows[s]]
        start[f"delay:{s}"] = best_delay
    left, coef = residual_after(combined, n_cols)
    start.update(n_cols.nominal_values(coef))
    return Candidate("sensor_delay", 0.0, left, start, note="delay grid per signal")
