"""The sim-to-real gap diagnosis: localise -> screen -> fit -> rank, on recorded runs.

Stages (each a module of ``hil_plant.gap``)::

    split      held-out data: the last run when there are several, else the later
               ``held_out_fraction`` of the only run (the fit never sees it)
    nominal    the config's model on every run: the gap before any change
    windows    fit windows: stretches of the fit data where the nominal gap is largest, plus stretches
               spread evenly over it, up to ``fit_budget_s`` seconds of data (a fit then simulates
               seconds, not minutes)
    re-fit     the nominal drift parameters alone (``GapPlant.nominal``): the gap they close is drift,
               not a missing effect; a re-fitted value is kept only where it grows no signal's
               held-out gap beyond the noise (``baseline``), else the config's stands
    localise   where the re-fitted model's gap lives: by signal, regime, time and frequency
    screen     every effect of the library scored by linearised sensitivity (``screen``)
    fit        the ``top_k`` most promising effects fitted with the nominal parameters free; the two
               leading on held-out data fitted on where their evaluation budget stopped them
    pairs      unless the best single leaves no gap: the best singles two by two, and the best single
               with the ``second_from`` effects a second screen finds in the gap it leaves (two
               effects present together; a weaker one hides behind the stronger in the first screen)
    rank       every fit scored on the held-out data, by signal and regime; verdict, and the
               model-form floor: where a gap lives that the explanation leaves (``rank``)

All gaps are NRMSE (``metrics``). The held-out figures are what the ranking and the verdict use.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import multiprocessing
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hil_plant.gap.baseline import Move, held_out_scorer, judge_refit
from hil_plant.gap.data import MeasuredRun
from hil_plant.gap.effects import FitParam, PlantEffect, output_effect
from hil_plant.gap.evaluate import Evaluator, Segment, Window
from hil_plant.gap.fit import FitResult, fit
from hil_plant.gap.localise import RegimeShare, SignalLocation, localise
from hil_plant.gap.metrics import combined_gap, excess, noise_floor, nrmse, signal_range
from hil_plant.gap.plants import GapPlant
from hil_plant.gap.rank import (
    Entry,
    HeldOut,
    calibration_pair_earns,
    finish,
    held_out_score,
    indistinguishable,
    ranking_order,
    remainder,
    verdict,
)
from hil_plant.gap.regimes import BoolArray, exclusive_regimes, tag_regimes
from hil_plant.gap.screen import Candidate, screen
from hil_plant.models.base import FloatArray, ModelParams
from hil_plant.progress import Stage

#: The share of the screen windows' gap an effect must be able to remove to be fitted at all.
SCREEN_MIN_EXPLAINED = 0.02
#: How many of the leading single fits are continued past their budget, and how many times
#: (``_Fits._continued``).
CONTINUE_LEADERS = 2
CONTINUE_ROUNDS = 2
#: The least gap scale of an integrator's reading, as a share of the largest (``_set_gap_scale``).
INTEGRATOR_SCALE_SHARE = 0.25


def _worth_fitting(candidates: Sequence[Candidate]) -> bool:
    return any(c.explained > SCREEN_MIN_EXPLAINED for c in candidates)


@dataclass(frozen=True)
class Options:
    """Knobs of the diagnosis; the defaults are what ``hil-plant diagnose`` uses."""

    held_out_fraction: float = 0.4
    fit_budget_s: float | None = None  # seconds of fit windows (None: the plant's)
    screen_budget_s: float | None = None
    window_s: float = 2.0
    top_k: int = 3
    pair_from: int = 3
    second_from: int = 2  # effects a second screen on the best single's residual pairs with it
    max_nfev: int = 12
    explained_share: float = 0.5  # of the excess held-out gap, for "explained"
    # NRMSE above the noise floor below which a signal has no gap: the model-form error a nominal
    # model leaves against a rig within a few percent of it, after the re-fit. On the blind
    # benchmark's ten clean hst rigs (another integrator, other forms, +-3 % on twelve parameters,
    # five of them never re-fitted) the largest was 0.26 %; this is over twice that
    no_gap_excess: float = 0.006
    # an explanation must close at least this much of the combined NRMSE (the root mean square over
    # the signals: a gap of no_gap_excess on one of five signals is 0.0027 of it)
    min_closed_excess: float = 0.0025
    pair_margin_pct: float = 10.0  # a pair must close this many more points than its best single
    signals: tuple[str, ...] | None = None  # compare only these readings (None: all present)
    exclude_signals: tuple[str, ...] = ()  # withhold these readings (a channel the rig lacks)
    effects: tuple[str, ...] | None = None  # screen only these effects (None: the whole library)
    quiet: bool = False
    workers: int = 2  # processes for the independent fits (1 inside a benchmark worker)
    # the fits as tasks on the Dask cluster at this address instead of forked processes
    scheduler: str | None = None


@dataclass
class Diagnosis:
    """Everything the report and diagnosis.json show."""

    plant: str
    config: str
    runs: list[str]
    signals: list[str]
    held_out: str
    gap_before: dict[str, float]
    gap_before_all: dict[str, float]
    nominal_refit: dict[str, float]
    gap_nominal_refit: dict[str, float]
    floors: dict[str, float]
    locations: list[SignalLocation]
    where: list[dict[str, Any]]  # by regime: share of each signal's gap, first and last sample
    stretches: list[dict[str, Any]]  # contiguous stretches of a regime with the largest shares
    screen: list[Candidate]
    ranking: list[Entry]
    verdict: str
    indistinguishable: list[list[str]]
    nominal_held_out: HeldOut
    timings: dict[str, float]
    traces: dict[str, Any]
    regime_time: dict[str, float]
    not_applicable: dict[str, str]
    notes: list[str] = field(default_factory=list)
    frames_simulated: int = 0
    withheld: list[str] = field(default_factory=list)
    # the config model's and the re-fit's gap on the fit windows: the data the re-fit was fitted on
    # (the held-out figures above are where it is judged)
    gap_fit_before: dict[str, float] = field(default_factory=dict)
    gap_fit_refit: dict[str, float] = field(default_factory=dict)
    fit_windows_s: float = 0.0
    # readings of the model left out of the comparison, and why (not in a file, withheld, integrating)
    not_compared: dict[str, str] = field(default_factory=dict)
    regime_time_exclusive: dict[str, float] = field(default_factory=dict)
    nominal_config: dict[str, float] = field(default_factory=dict)  # the re-fitted parameters' config values
    # the re-fit as fitted, each parameter's move with the baseline's decision, and the held-out
    # NRMSE per signal at the config's values, the re-fit's and the baseline's (``baseline``);
    # ``nominal_refit`` holds the baseline's values
    refit_fitted: dict[str, float] = field(default_factory=dict)
    refit_moves: list[Move] = field(default_factory=list)
    refit_kept: str = "all"
    refit_held_out: dict[str, dict[str, float]] = field(default_factory=dict)
    # the model-form floor: per signal and regime of the exclusive partition, the held-out excess
    # left above ``no_gap_excess`` by the explanation (or the baseline when there is none), and
    # whether the explanation acts there (``model_floor``)
    model_floor: list[dict[str, Any]] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        def num(x: float) -> float | None:
            return round(float(x), 6) if math.isfinite(x) else None

        def shares(regimes: Sequence[RegimeShare]) -> dict[str, dict[str, float | None]]:
            return {
                r.regime: {
                    "time_fraction": num(r.time_fraction),
                    "share_of_gap": num(r.share_of_gap),
                    "nrmse": num(r.nrmse),
                }
                for r in regimes
            }

        return {
            "plant": self.plant,
            "config": self.config,
            "runs": self.runs,
            "signals": self.signals,
            "withheld_signals": self.withheld,
            "held_out": self.held_out,
            "gap_before": {s: num(v) for s, v in self.gap_before.items()},
            "gap_before_all_data": {s: num(v) for s, v in self.gap_before_all.items()},
            "nominal_refit": {k: num(v) for k, v in self.nominal_refit.items()},
            "nominal_config": {k: num(v) for k, v in self.nominal_config.items()},
            "gap_nominal_refit": {s: num(v) for s, v in self.gap_nominal_refit.items()},
            "refit": {
                "kept": self.refit_kept,
                "fitted": {k: num(v) for k, v in self.refit_fitted.items()},
                "params": [
                    {
                        "name": m.name,
                        "config": num(m.config),
                        "fitted": num(m.fitted),
                        "moved_pct": num(m.moved_pct),
                        "kept": m.kept,
                        "why": m.why,
                        "held_out_alone": {s: num(v) for s, v in m.alone.items()},
                    }
                    for m in self.refit_moves
                ],
                "held_out": {
                    which: {s: num(v) for s, v in gaps.items()} for which, gaps in self.refit_held_out.items()
                },
            },
            "noise_floor": {s: num(v) for s, v in self.floors.items()},
            "fit_windows": {
                "seconds": num(self.fit_windows_s),
                "gap_before": {s: num(v) for s, v in self.gap_fit_before.items()},
                "gap_nominal_refit": {s: num(v) for s, v in self.gap_fit_refit.items()},
            },
            "not_compared": dict(self.not_compared),
            "where": [
                {
                    "signal": w["signal"],
                    "regime": w["regime"],
                    "t_start_s": num(w["t_start_s"]),
                    "t_end_s": num(w["t_end_s"]),
                    "share_of_gap": num(w["share_of_gap"]),
                    "time_share": num(w["time_share"]),
                    "share_of_total": num(w["share_of_total"]),
                    "run": w["run"],
                }
                for w in self.where
            ],
            "stretches": [
                {
                    "signal": w["signal"],
                    "regime": w["regime"],
                    "t_start_s": num(w["t_start_s"]),
                    "t_end_s": num(w["t_end_s"]),
                    "share_of_gap": num(w["share_of_gap"]),
                    "share_of_total": num(w["share_of_total"]),
                    "run": w["run"],
                }
                for w in self.stretches
            ],
            "by_regime": {loc.signal: shares(loc.regimes) for loc in self.locations},
            # the same over the exclusive partition of the regimes: time shares add up to 1
            "by_regime_exclusive": {loc.signal: shares(loc.partition) for loc in self.locations},
            "regime_time": {k: num(v) for k, v in self.regime_time.items()},
            "regime_time_exclusive": {k: num(v) for k, v in self.regime_time_exclusive.items()},
            "spectrum": {
                loc.signal: {
                    "peaks_hz": [num(f) for f in loc.spectrum.peaks_hz],
                    "band_share": {k: num(v) for k, v in loc.spectrum.band_share.items()},
                    "coherence_with_inputs": {k: num(v) for k, v in loc.spectrum.coherence.items()},
                }
                for loc in self.locations
                if loc.spectrum is not None
            },
            "screen": [
                {
                    "effect": c.effect_id,
                    "explained": num(c.explained),
                    "start": {k: num(v) for k, v in c.start.items()},
                }
                for c in self.screen
            ],
            "ranking": [
                {
                    "effect": e.name,
                    "effects": list(e.effects),
                    "params": {k: num(v) for k, v in e.params.items()},
                    "params_ci": {k: [num(lo), num(hi)] for k, (lo, hi) in e.ci.items() if k in e.params},
                    "nominal_params": {k: num(v) for k, v in e.nominal.items()},
                    "gap_after": {s: num(v) for s, v in e.held_out.per_signal.items()},
                    "gap_after_by_regime": {
                        s: {r: num(v) for r, v in by.items()} for s, by in e.held_out.by_regime.items()
                    },
                    "shrink_pct": num(e.shrink_pct),
                    "closed_excess_pct": num(e.closed_excess_pct),
                    "shrink_by_signal_pct": {
                        s: num(100.0 * (self.gap_nominal_refit[s] - v) / self.gap_nominal_refit[s])
                        if self.gap_nominal_refit.get(s, 0.0) > 0
                        else None
                        for s, v in e.held_out.per_signal.items()
                    },
                    "held_out": True,
                    "within_tolerance": e.within_tolerance,
                    "qualifies": e.qualifies,
                    "partly": e.partly,
                    "acts_in": [list(c) for c in e.acts_in],
                    "closed_where_acts_pct": num(e.closed_where_acts_pct),
                    "remainder": [list(c) for c in e.remainder_cells],
                    "notes": e.notes,
                }
                for e in self.ranking
            ],
            "verdict": self.verdict,
            "model_form_floor": [
                {
                    "signal": c["signal"],
                    "regime": c["regime"],
                    "time_share": num(c["time_share"]),
                    "excess_baseline": num(c["excess_baseline"]),
                    "excess_left": num(c["excess_left"]),
                    "share_of_remainder": num(c["share_of_remainder"]),
                    "explanation_acts": c["explanation_acts"],
                }
                for c in self.model_floor
            ],
            "indistinguishable": self.indistinguishable,
            "not_applicable": self.not_applicable,
            "timings_s": {k: round(v, 3) for k, v in self.timings.items()},
            "frames_simulated": self.frames_simulated,
            "notes": self.notes,
        }


def compared_signals(plant: GapPlant, runs: Sequence[MeasuredRun], options: Options) -> list[str]:
    """Readings present in every run, minus integrating ones and withheld ones."""
    names = [s for s in plant.model.output_names if all(s in run.readings for run in runs)]
    names = [s for s in names if s not in plant.not_compared and s not in options.exclude_signals]
    if options.signals is not None:
        names = [s for s in names if s in options.signals]
    return names


def not_compared(
    plant: GapPlant, runs: Sequence[MeasuredRun], signals: Sequence[str], options: Options
) -> dict[str, str]:
    """Each reading of the model that is not compared, and why: the user sees what was left out."""
    why: dict[str, str] = {}
    for name in plant.model.output_names:
        if name in signals:
            continue
        lacking = [run for run in runs if name in run.missing_readings]
        if lacking:
            where = ", ".join(run.path for run in lacking)
            why[name] = f"{lacking[0].missing_readings[name]} in {where}"
        elif name in options.exclude_signals:
            why[name] = "withheld (--withhold)"
        elif name in plant.not_compared:
            why[name] = "an integral of another reading: a small error in that one grows without bound here"
        else:
            why[name] = "not among the signals asked for"
    return why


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
    """Fit windows (module docstring): half by nominal gap energy, half spread evenly."""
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


def _effects(plant: GapPlant, evaluator: Evaluator, options: Options) -> list[PlantEffect]:
    found = list(plant.effects.values())
    dt = evaluator.runs[0].dt_s
    spans = {s: float(np.mean([sp[s] for sp in evaluator.spans])) for s in evaluator.signals}
    for effect_id in ("sensor_delay", "sensor_bias_gain"):
        found.append(output_effect(effect_id, evaluator.signals, spans, dt))
    if options.effects is not None:
        found = [e for e in found if e.effect_id in options.effects]
    return found


def _nominal_values(params: Sequence[FitParam]) -> dict[str, float]:
    return {p.name: p.null for p in params}


def diagnose(
    plant: GapPlant,
    params: ModelParams,
    runs: Sequence[MeasuredRun],
    options: Options | None = None,
    config_path: str = "",
) -> Diagnosis:
    """Run the whole diagnosis (module docstring) on recorded runs."""
    options = options or Options()
    timings: dict[str, float] = {}
    clock = time.perf_counter()

    def lap(stage: str) -> None:
        nonlocal clock
        now = time.perf_counter()
        timings[stage] = timings.get(stage, 0.0) + now - clock
        clock = now

    signals = compared_signals(plant, runs, options)
    if not signals:
        from hil_plant.errors import DataError

        raise DataError(runs[0].path, "no reading left to compare after the withheld channels")
    fit_segments, held_segments, held_text = split(runs, options.held_out_fraction)
    # a run's first state comes from its first samples (pressures, speed, position), but never from
    # a withheld channel
    start_readings = [s for s in plant.model.output_names if s not in options.exclude_signals]
    evaluator = Evaluator(plant, params, runs, signals, start_readings=start_readings)
    nominal_params = plant.nominal_params(evaluator.params)
    regimes = [tag_regimes(run, plant.regimes) for run in runs]

    # the config's model as it stands
    with Stage("nominal", len(runs), options.quiet) as bar:
        nominal_readings = evaluator.set_reference({})
        bar.advance(len(runs))
    gap_before = _segment_gaps(runs, nominal_readings, held_segments, signals)
    gap_before_all = _segment_gaps(
        runs, nominal_readings, [Segment(r, 0, run.n) for r, run in enumerate(runs)], signals
    )
    lap("nominal")

    energy = _energy(runs, nominal_readings, signals)
    fit_budget = options.fit_budget_s if options.fit_budget_s is not None else plant.fit_budget_s
    screen_budget = options.screen_budget_s if options.screen_budget_s is not None else plant.screen_budget_s
    # the fit windows follow the config model's gap; the nominal re-fit and every effect's fit use
    # them, and only the screen's (below) follow the gap the re-fit leaves as well
    windows = choose_windows(runs, fit_segments, energy, fit_budget, options.window_s, plant.warmup_s)
    _set_gap_scale(evaluator, runs, nominal_readings, windows, signals)

    floors = {}
    for s in signals:
        measured = np.concatenate([runs[g.run].readings[s][g.start : g.stop] for g in held_segments])
        floors[s] = noise_floor(measured, name=s)

    # drift of the known parameters first; the re-fit becomes the baseline only where it does not
    # make the held-out data worse (``baseline``)
    with Stage("nominal re-fit", 1, options.quiet) as bar:
        refit = fit(evaluator, windows, nominal_params, max_nfev=options.max_nfev)
        baseline = judge_refit(
            held_out_scorer(evaluator, held_segments, floors, regimes),
            _nominal_values(nominal_params),
            refit.values,
            floors,
        )
        bar.advance()
    nominal_values = baseline.values
    refit_readings = evaluator.set_reference(nominal_values)
    fit_data = [Segment(w.run, w.start, w.stop) for w in windows]
    gap_fit_before = _segment_gaps(runs, nominal_readings, fit_data, signals)
    gap_fit_refit = _segment_gaps(runs, refit_readings, fit_data, signals)
    refit_energy = _energy(runs, refit_readings, signals)
    # the screen looks where the re-fitted gap is and where the config's was (half each): an effect
    # the re-fit half-absorbed is still seen where it first showed; the fits keep the re-fit's
    # windows, which cover the fit data evenly and its largest gaps (fits on the screen's windows
    # found a weak stiction more often in the benchmark, but on the MR damper's real run they let
    # the press's loop parameters drift: held-out displacement 2.5 % against the re-fit's 1.8 %)
    mixed = [
        0.5 * a / (float(np.sum(a)) or 1.0) + 0.5 * b / (float(np.sum(b)) or 1.0)
        for a, b in zip(refit_energy, energy, strict=True)
    ]
    screen_windows = choose_windows(
        runs, fit_segments, mixed, screen_budget, options.window_s, plant.warmup_s
    )
    # effects are weighed against the gap the re-fit leaves on the fit windows
    _set_gap_scale(evaluator, runs, refit_readings, windows, signals)
    lap("nominal re-fit")

    held_nominal = baseline.held
    locations = localise(runs, refit_readings, regimes, signals, plant.model.input_names)
    where, stretches = _where(runs, regimes, locations, held_nominal, signals)
    lap("localise")

    effects = _effects(plant, evaluator, options)
    with Stage("screen", len(effects), options.quiet) as bar:
        # the whole fit data, past each segment's warm-up: where spectral lines are refined
        warm = [round(plant.warmup_s / runs[g.run].dt_s) for g in fit_segments]
        record = [
            Window(g.run, g.start + w, g.stop, g.start)
            for g, w in zip(fit_segments, warm, strict=True)
            if g.stop - g.start > w
        ]
        candidates = screen(
            evaluator, screen_windows, nominal_params, nominal_values, effects, bar.advance, record
        )
    gap_present = not all(
        excess(v, floors[s]) <= options.no_gap_excess for s, v in held_nominal.per_signal.items()
    )
    if gap_present and not _worth_fitting(candidates):
        # The screen lets the nominal parameters re-adjust, linearised, on its few seconds of
        # windows; there they can mimic an effect that the re-fit on the whole fit data did not
        # take (a pressure transducer's 5 % gain and 2 bar offset, which the supply setting and
        # the flow gain reproduced on one 2 s window of a log from rest, left the gap to the
        # screen as explained by drift). A gap the re-fit left, with nothing worth fitting, is
        # screened again with the nominal parameters held.
        with Stage("screen (nominal held)", len(effects), options.quiet) as bar:
            candidates = screen(
                evaluator, screen_windows, nominal_params, nominal_values, effects, bar.advance, record,
                hold_nominal=True,
            )  # fmt: skip
    lap("screen")

    by_id = {e.effect_id: e for e in effects}
    entries: list[Entry] = []
    if gap_present:
        fits = _Fits(
            evaluator, windows, nominal_params, held_segments, floors, regimes, options, held_nominal
        )
        entries = fits.singles(candidates, by_id, nominal_values)
        lap("fit")
        singles = sorted((e for e in entries if e.closed_excess_pct > 0.0), key=lambda e: e.held_out.gap)
        specs = fits.pair_specs(singles, by_id, effects, nominal_values, screen_windows, record)
        fitted_pairs = fits.stage("pairs", [(members, start) for members, start, _ in specs])
        for (members, _, best_single), pair in zip(specs, fitted_pairs, strict=True):
            fits.judge_pair(pair, members, best_single, singles[0])
            entries.append(pair)
        lap("pairs")

    ranking = ranking_order(entries)
    result_verdict = verdict(ranking, held_nominal, floors, options.no_gap_excess)
    twins = indistinguishable(ranking, held_nominal) if result_verdict != "no_gap" else []
    floor_cells = (
        model_floor(ranking, held_nominal, options.no_gap_excess) if result_verdict != "no_gap" else []
    )
    traces = _traces(evaluator, runs, held_segments, nominal_readings, nominal_values, ranking, regimes)
    lap("rank")
    regime_time = _time_shares(runs, regimes)
    regime_time_exclusive = _time_shares(runs, [exclusive_regimes(tags) for tags in regimes])
    notes = [note for run in runs for note in run.notes]
    slowest = max(run.dt_s for run in runs)
    substeps = evaluator.substeps_for(slowest)
    if substeps > 1:
        notes.append(
            f"logged every {slowest * 1e3:g} ms, slower than the fits' {plant.fit_step_s * 1e3:g} ms"
            f" step: integrated in {substeps} sub-steps per sample, each"
            " interval driven by the mean of the inputs either side; where within a sample a command"
            " stepped is not known, and the transients after steps may carry a gap of that alone"
        )
    return Diagnosis(
        plant=plant.name,
        config=config_path,
        runs=[run.path for run in runs],
        signals=signals,
        held_out=held_text,
        gap_before=gap_before,
        gap_before_all=gap_before_all,
        nominal_refit={k: nominal_values[k] for k in refit.values},
        gap_nominal_refit=held_nominal.per_signal,
        floors=floors,
        locations=locations,
        where=where,
        stretches=stretches,
        screen=candidates,
        ranking=ranking,
        verdict=result_verdict,
        indistinguishable=twins,
        nominal_held_out=held_nominal,
        timings=timings,
        traces=traces,
        regime_time=regime_time,
        not_applicable=dict(plant.not_applicable),
        notes=notes,
        frames_simulated=evaluator.simulations,
        withheld=[s for s in options.exclude_signals if all(s in run.readings for run in runs)],
        gap_fit_before=gap_fit_before,
        gap_fit_refit=gap_fit_refit,
        fit_windows_s=sum(w.stop - w.start for w in windows) * runs[0].dt_s,
        not_compared=not_compared(plant, runs, signals, options),
        regime_time_exclusive=regime_time_exclusive,
        nominal_config=_nominal_values(nominal_params),
        model_floor=floor_cells,
        refit_fitted=dict(refit.values),
        refit_moves=baseline.moves,
        refit_kept=baseline.kept,
        refit_held_out={
            "config": dict(baseline.config.per_signal),
            "refit": dict(baseline.refit.per_signal),
            "baseline": dict(baseline.held.per_signal),
        },
    )


def _time_shares(runs: Sequence[MeasuredRun], tags: Sequence[dict[str, Any]]) -> dict[str, float]:
    """Each regime's share of all the samples of the runs."""
    n_total = sum(run.n for run in runs)
    return {regime: sum(int(np.count_nonzero(t[regime])) for t in tags) / n_total for regime in tags[0]}


def _where(
    runs: Sequence[MeasuredRun],
    regimes: Sequence[dict[str, Any]],
    locations: Sequence[Any],
    held_nominal: HeldOut,
    signals: Sequence[str],
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Where the gap lives, by signal and regime and by stretch, largest share of the whole first.

    The weight of a regime or stretch in the whole gap is its share of its signal's squared gap
    times that signal's share of the squared gap over all signals (a large share of a tiny gap is
    not where the gap lives)."""
    all_energy = {s: held_nominal.per_signal[s] ** 2 for s in signals}
    total_energy = sum(all_energy.values()) or 1.0
    where: list[dict[str, Any]] = []
    for loc in locations:
        for share in loc.regimes:
            if share.time_fraction <= 0.0 or share.share_of_gap <= 0.0:
                continue
            first, last = _regime_extent(runs, regimes, share.regime)
            where.append(
                {
                    "signal": loc.signal,
                    "regime": share.regime,
                    "run": first[0],
                    "t_start_s": first[1],
                    "t_end_s": last[1],
                    "share_of_gap": share.share_of_gap,
                    "time_share": share.time_fraction,
                    "share_of_total": share.share_of_gap * all_energy[loc.signal] / total_energy,
                }
            )
    where.sort(key=lambda item: -float(item["share_of_total"]))
    stretches = []
    for loc in locations:
        for item in loc.stretches:
            stretches.append(
                {**item, "share_of_total": item["share_of_gap"] * all_energy[loc.signal] / total_energy}
            )
    stretches = sorted(stretches, key=lambda item: -item["share_of_total"])[:12]
    return where, stretches


@dataclasses.dataclass
class _Fits:
    """The fits of the effects (singles, then pairs) on the fit windows, judged on held-out data."""

    evaluator: Evaluator
    windows: Sequence[Window]
    nominal_params: Sequence[FitParam]
    held_segments: Sequence[Segment]
    floors: dict[str, float]
    regimes: Sequence[dict[str, Any]]
    options: Options
    held_nominal: HeldOut

    def stage(self, stage: str, jobs: Sequence[tuple[list[PlantEffect], dict[str, float]]]) -> list[Entry]:
        """The fits of one stage, with its progress bar."""
        with Stage(stage, len(jobs), self.options.quiet) as bar:
            return _fit_all(
                self.evaluator,
                self.windows,
                self.nominal_params,
                self.held_segments,
                self.floors,
                self.regimes,
                self.options,
                jobs,
                bar.advance,
            )

    def finish(self, entry: Entry, params: Sequence[FitParam]) -> None:
        options = self.options
        finish(
            entry,
            self.held_nominal,
            options.explained_share,
            params,
            options.min_closed_excess,
            options.no_gap_excess,
        )

    def singles(
        self, candidates: Sequence[Candidate], by_id: dict[str, PlantEffect], nominal_values: dict[str, float]
    ) -> list[Entry]:
        """The screen's leaders fitted one by one, each of its variants (which transducer) apart and the
        better on held-out data kept; ``by_id`` takes the effect as it was fitted."""
        chosen = [c for c in candidates if c.explained > SCREEN_MIN_EXPLAINED][: self.options.top_k]
        jobs: list[tuple[list[PlantEffect], dict[str, float]]] = []
        for c in chosen:
            full = by_id[c.effect_id]
            by_id[c.effect_id] = _restricted(full, c)
            jobs.append(([by_id[c.effect_id]], {**nominal_values, **c.start}))
            for only, start in c.variants:
                variant = dataclasses.replace(full, params=tuple(p for p in full.params if p.name in only))
                jobs.append(([variant], {**nominal_values, **start}))
        fitted = self.stage("fit", jobs)
        fitted = self._from_config(jobs, fitted)
        fitted = self._continued(jobs, fitted)
        best: dict[str, tuple[Entry, PlantEffect]] = {}
        for (job_effects, _), entry in zip(jobs, fitted, strict=True):
            held = best.get(entry.effects[0])
            if held is None or entry.held_out.gap < held[0].held_out.gap:
                best[entry.effects[0]] = (entry, job_effects[0])
        entries = []
        for effect_id, (entry, effect) in best.items():
            by_id[effect_id] = effect
            entries.append(entry)
        for entry in entries:
            self.finish(entry, by_id[entry.effects[0]].params)
        return entries

    def _from_config(
        self, jobs: Sequence[tuple[list[PlantEffect], dict[str, float]]], fitted: Sequence[Entry]
    ) -> list[Entry]:
        """Each fit again from the config's nominal values, where they do better on held-out data.

        A kept re-fit may have half-absorbed an effect in the nominal parameters (a seal's stiction
        as more Coulomb and less viscous friction); an effect's fit starts there and, beside the
        effect, the drift it no longer needs is a local minimum it seldom leaves (on a cylinder with
        bristle friction: 6 % of the held-out gap closed, 61 % with the same effect parameters and
        the config's friction). Where the effect's parameters with the config's nominal values do
        better on held-out data than the fit, the fit is run again from there, and the better of the
        two on held-out data stands."""
        config = _nominal_values(self.nominal_params)
        again: list[int] = []
        for k, entry in enumerate(fitted):
            if all(entry.nominal.get(name, value) == value for name, value in config.items()):
                continue
            reset = held_out_score(
                self.evaluator, self.held_segments, {**entry.params, **config}, self.floors, self.regimes
            )
            if reset.gap < entry.held_out.gap:
                again.append(k)
        if not again:
            return list(fitted)
        refits = self.stage(
            "fit (config nominal)", [(jobs[k][0], {**config, **fitted[k].params}) for k in again]
        )
        chosen = list(fitted)
        for k, entry in zip(again, refits, strict=True):
            if entry.held_out.gap < chosen[k].held_out.gap:
                chosen[k] = entry
        return chosen

    def _continued(
        self, jobs: Sequence[tuple[list[PlantEffect], dict[str, float]]], fitted: Sequence[Entry]
    ) -> list[Entry]:
        """The leading fits continued where their budget stopped them.

        A fit has ``max_nfev`` evaluations, which most fits spend before any tolerance stops them.
        The ``CONTINUE_LEADERS`` effects with the lowest held-out gaps, where their fit ran out of
        budget, are fitted again from where they stopped (with a fresh trust region), up to
        ``CONTINUE_ROUNDS`` times; the continued fit stands where it does better on held-out data.
        On an hst with air in the oil beside a make-up valve's floor the bulk modulus fit stopped at
        an air fraction of 0.7 %, closing 34 % of the held-out excess; the truth had 2 %, and two
        more budgets reached 2.3 %, closing 71 %. Only the leaders: the others seldom decide the
        verdict, and each continued fit costs a fit."""
        chosen = list(fitted)
        done: set[int] = set()
        for _ in range(CONTINUE_ROUNDS):
            leaders: list[int] = []
            for k in sorted(range(len(chosen)), key=lambda k: chosen[k].held_out.gap):
                if all(chosen[k].effects != chosen[j].effects for j in leaders):
                    leaders.append(k)
            again = [k for k in leaders[:CONTINUE_LEADERS] if chosen[k].fit_budget_spent and k not in done]
            if not again:
                break
            starts = [(jobs[k][0], {**chosen[k].nominal, **chosen[k].params}) for k in again]
            for k, entry in zip(again, self.stage("fit (continued)", starts), strict=True):
                if entry.held_out.gap < chosen[k].held_out.gap:
                    # the cost the fit started from is the first fit's
                    chosen[k] = dataclasses.replace(entry, fit_start_cost=chosen[k].fit_start_cost)
                else:
                    done.add(k)
        return chosen

    def pair_specs(
        self,
        singles: Sequence[Entry],
        by_id: dict[str, PlantEffect],
        effects: Sequence[PlantEffect],
        nominal_values: dict[str, float],
        screen_windows: Sequence[Window],
        record: Sequence[Window],
    ) -> list[tuple[list[PlantEffect], dict[str, float], float]]:
        """The pairs worth fitting, each with its start and its better single's closed share: the best
        singles two by two, and the best single with what a second screen finds in the gap it leaves
        (forward selection: a weaker second effect hides behind the first in the first screen, e.g. a
        supply droop behind a five-fold leakage). None where the best single leaves no gap."""
        options = self.options
        specs: list[tuple[list[PlantEffect], dict[str, float], float]] = []
        done = (
            bool(singles)
            and singles[0].qualifies
            and _leaves_no_gap(singles[0], self.floors, options.no_gap_excess)
        )
        if not singles or done:
            return specs
        for a, b in itertools.combinations(singles[: options.pair_from], 2):
            # from the better single as fitted, the other effect at half its single magnitude:
            # two effects that each explained the same part of the gap must not start doubled
            half = {
                p.name: p.null + 0.5 * (b.params[p.name] - p.null) if p.magnitude else b.params[p.name]
                for p in by_id[b.effects[0]].params
                if p.name in b.params
            }
            start = {**nominal_values, **a.nominal, **half, **a.params}
            best_single = max(a.closed_excess_pct, b.closed_excess_pct)
            specs.append(([by_id[a.effects[0]], by_id[b.effects[0]]], start, best_single))
        leader = singles[0]
        leader_values = {**nominal_values, **leader.nominal, **leader.params}
        paired = {frozenset(e.effect_id for e in spec[0]) for spec in specs}
        originals = {e.effect_id: e for e in effects}
        rest = [e for e in effects if e.effect_id != leader.effects[0]]
        with Stage("second screen", len(rest), options.quiet) as bar:
            seconds = screen(
                self.evaluator, screen_windows, self.nominal_params, leader_values, rest, bar.advance, record
            )
        for c in [c for c in seconds if c.explained > SCREEN_MIN_EXPLAINED][: options.second_from]:
            if frozenset((leader.effects[0], c.effect_id)) in paired:
                continue
            second = _restricted(originals[c.effect_id], c)
            specs.append(
                ([by_id[leader.effects[0]], second], {**leader_values, **c.start}, leader.closed_excess_pct)
            )
        return specs

    def judge_pair(
        self, pair: Entry, members: Sequence[PlantEffect], best_single: float, leader: Entry
    ) -> None:
        """A fitted pair's standing: it must beat its better single clearly (by the margin, or by half
        of what that single leaves when it leaves less than twice the margin) and need both members;
        and a pair with a transducer's gain and offset, which soak up what any model leaves on that
        signal, must beat the best single where the calibration acts."""
        options = self.options
        self.finish(pair, tuple(p for m in members for p in m.params))
        margin = min(options.pair_margin_pct, 0.5 * max(100.0 - best_single, 0.0))
        members_on = all(not _within(pair.params, m.params) for m in members)
        if pair.closed_excess_pct < best_single + margin or not members_on:
            pair.qualifies = pair.partly = False
            pair.notes.append("not clearly better than its better single effect")
        why = calibration_pair_earns(
            pair, leader, self.floors, options.pair_margin_pct, options.min_closed_excess
        )
        if why:
            pair.qualifies = pair.partly = False
            pair.notes.append(why)


_JOB_CONTEXT: dict[str, Any] = {}


def _fit_job(index: int) -> Entry:
    context = _JOB_CONTEXT
    effects, start = context["jobs"][index]
    return _fit_entry(
        context["evaluator"],
        context["windows"],
        effects,
        context["nominal"],
        start,
        context["held"],
        context["floors"],
        context["regimes"],
        context["options"],
    )


def _fit_all(
    evaluator: Evaluator,
    windows: Sequence[Window],
    nominal_params: Sequence[FitParam],
    held_segments: Sequence[Segment],
    floors: dict[str, float],
    regimes: Sequence[dict[str, BoolArray]],
    options: Options,
    jobs: Sequence[tuple[list[PlantEffect], dict[str, float]]],
    advance: Any,
) -> list[Entry]:
    """Fit each job (effects, start); in ``options.workers`` forked processes when there are several.

    The fits are independent: a forked worker inherits the compiled plant and the evaluator's
    reference trajectories, so nothing is pickled but the job's index and its result.
    """
    _JOB_CONTEXT.update(
        evaluator=evaluator,
        windows=windows,
        nominal=nominal_params,
        held=held_segments,
        floors=floors,
        regimes=regimes,
        options=options,
        jobs=list(jobs),
    )
    results: list[Entry] = []
    if options.scheduler is not None and jobs:
        try:
            return _fit_on_cluster(options.scheduler, advance)
        finally:
            _JOB_CONTEXT.clear()
    try:
        workers = min(options.workers, len(jobs))
        if workers > 1 and not multiprocessing.current_process().daemon:
            with multiprocessing.get_context("fork").Pool(workers) as pool:
                for entry in pool.imap(_fit_job, range(len(jobs))):
                    results.append(entry)
                    advance()
        else:
            for index in range(len(jobs)):
                results.append(_fit_job(index))
                advance()
    finally:
        _JOB_CONTEXT.clear()
    return results


def _fit_on_cluster(scheduler: str, advance: Any) -> list[Entry]:
    """The fits of ``_JOB_CONTEXT`` as tasks on a Dask cluster (``hil_plant.campaign.engine``):
    the context goes to every worker once (the evaluator rebuilt there, ``Evaluator.__reduce__``),
    each task carries a job's index; the entries come back in the jobs' order."""
    from hil_plant.campaign.engine import Engine

    context = dict(_JOB_CONTEXT)
    # a fit on a worker runs in-process: no pool of its own, no second cluster
    context["options"] = dataclasses.replace(context["options"], scheduler=None, workers=1)
    count = len(context["jobs"])
    entries: dict[int, Entry] = {}
    with Engine(scheduler, where="diagnose") as engine:
        shared = engine.client.scatter(context, broadcast=True)
        for index, entry, error in engine.unordered(_fit_remote, range(count), context=shared):
            if error is not None or entry is None:
                raise RuntimeError(f"fit {index} was lost on the cluster: {error}")
            entries[index] = entry
            advance()
    return [entries[i] for i in range(count)]


def _fit_remote(index: int, context: dict[str, Any]) -> Entry:
    """One fit on a Dask worker, from the shared context."""
    effects, start = context["jobs"][index]
    return _fit_entry(
        context["evaluator"], context["windows"], effects, context["nominal"], start, context["held"],
        context["floors"], context["regimes"], context["options"],
    )  # fmt: skip


def model_floor(ranking: Sequence[Entry], baseline: HeldOut, no_gap_excess: float) -> list[dict[str, Any]]:
    """Where a gap lives that the explanation (the first entry that qualifies or partly qualifies)
    leaves, or the baseline when there is none: per signal and regime, largest first."""
    best = next((e for e in ranking if e.qualifies or e.partly), None)
    held = best.held_out if best is not None else baseline
    cells = remainder(held, no_gap_excess)
    energy = held.energy()
    total = sum(energy[c] for c in cells) or 1.0
    return [
        {
            "signal": s,
            "regime": r,
            "time_share": held.time_share.get(r, 0.0),
            "excess_baseline": baseline.cell_excess.get(s, {}).get(r, math.nan),
            "excess_left": held.cell_excess[s][r],
            "share_of_remainder": energy[(s, r)] / total,
            "explanation_acts": best is not None and (s, r) in best.acts_in,
        }
        for s, r in cells
    ]


def _leaves_no_gap(entry: Entry, floors: dict[str, float], no_gap_excess: float) -> bool:
    """True when what an entry leaves on the held-out data would be called no gap (every signal's
    excess over its noise floor within ``no_gap_excess``): then there is no second effect to seek."""
    return all(excess(v, floors.get(s, 0.0)) <= no_gap_excess for s, v in entry.held_out.per_signal.items())


def _restricted(effect: PlantEffect, candidate: Candidate) -> PlantEffect:
    """The effect with only the parameters the screen chose (one transducer's gain and offset)."""
    if not candidate.only:
        return effect
    return dataclasses.replace(effect, params=tuple(p for p in effect.params if p.name in candidate.only))


def _regime_extent(
    runs: Sequence[MeasuredRun], regimes: Sequence[dict[str, BoolArray]], regime: str
) -> tuple[tuple[int, float], tuple[int, float]]:
    """((run, time) of the first sample, (run, time) of the last sample) in a regime."""
    first: tuple[int, float] | None = None
    last: tuple[int, float] = (0, 0.0)
    for r, (run, tags) in enumerate(zip(runs, regimes, strict=True)):
        marks = np.flatnonzero(tags[regime])
        if marks.size:
            if first is None:
                first = (r, float(run.time_s[marks[0]]))
            last = (r, float(run.time_s[marks[-1]]))
    return first or (0, 0.0), last


def _set_gap_scale(
    evaluator: Evaluator,
    runs: Sequence[MeasuredRun],
    readings: Sequence[dict[str, FloatArray]],
    windows: Sequence[Window],
    signals: Sequence[str],
) -> None:
    """Each signal's gap on the windows (at least twice its noise floor): the fits' relative weights.

    A reading of an integrator (``Evaluator.integrator_readings``: a cylinder's position) has a
    scale of at least ``INTEGRATOR_SCALE_SHARE`` of the largest one. Its error is the integral of
    the speed error, which the speed reading charges already; with the small gap of a position
    that the model tracks well (0.24 % of its range against 4.8 % on the bore-side pressure, on a
    cylinder with stick-slip), one slip that a candidate places differently would otherwise
    outweigh every pressure: the true bristle friction cost more than none on the fit windows."""
    for s in signals:
        measured = np.concatenate([runs[w.run].readings[s][w.start : w.stop] for w in windows])
        model = np.concatenate([readings[w.run][s][w.start : w.stop] for w in windows])
        window_gap = nrmse(measured, model, name=s) if np.all(np.isfinite(model)) else 1.0
        evaluator.gap_scale[s] = max(window_gap, 2.0 * noise_floor(measured, name=s), 1e-4)
    largest = max((evaluator.gap_scale[s] for s in signals), default=0.0)
    for s in evaluator.integrator_readings():
        evaluator.gap_scale[s] = max(evaluator.gap_scale[s], INTEGRATOR_SCALE_SHARE * largest)


def _energy(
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


def _within(values: dict[str, float], params: Sequence[FitParam]) -> bool:
    magnitudes = [p for p in params if p.magnitude]
    return all(abs(values.get(p.name, p.null) - p.null) <= p.tolerance for p in magnitudes)


def _segment_gaps(
    runs: Sequence[MeasuredRun],
    readings: Sequence[dict[str, FloatArray]],
    segments: Sequence[Segment],
    signals: Sequence[str],
) -> dict[str, float]:
    gaps = {}
    for s in signals:
        measured = np.concatenate([runs[g.run].readings[s][g.start : g.stop] for g in segments])
        model = np.concatenate([readings[g.run][s][g.start : g.stop] for g in segments])
        gaps[s] = nrmse(measured, model, name=s) if np.all(np.isfinite(model)) else math.inf
    return gaps


def _fit_entry(
    evaluator: Evaluator,
    windows: Sequence[Window],
    effects: Sequence[PlantEffect],
    nominal_params: Sequence[FitParam],
    start: dict[str, float],
    held_segments: Sequence[Segment],
    floors: dict[str, float],
    regimes: Sequence[dict[str, BoolArray]],
    options: Options,
) -> Entry:
    params = [p for e in effects for p in e.params]
    seen: set[str] = set()
    unique = []
    for p in [*params, *nominal_params]:
        if p.name not in seen:
            unique.append(p)
            seen.add(p.name)
    fixed: dict[str, float] = {}
    for e in effects:
        fixed.update(e.fixed)
    result: FitResult = fit(evaluator, windows, unique, start=start, fixed=fixed, max_nfev=options.max_nfev)
    if os.environ.get("HIL_PLANT_GAP_DEBUG"):
        print(
            "fit",
            [e.effect_id for e in effects],
            result.start_cost,
            result.cost,
            result.nfev,
            result.message,
            {k: round(float(v), 6) for k, v in result.values.items()},
            file=sys.stderr,
        )
    values = result.all_values
    held = held_out_score(evaluator, held_segments, values, floors, regimes)
    effect_names = {p.name for p in params}
    return Entry(
        effects=tuple(e.effect_id for e in effects),
        params={k: v for k, v in values.items() if k in effect_names},
        ci={k: v for k, v in result.ci.items()},
        nominal={k: v for k, v in values.items() if k not in effect_names},
        held_out=held,
        fit_cost=result.cost,
        fit_start_cost=result.start_cost,
        fit_budget_spent=result.budget_spent,
    )


def _traces(
    evaluator: Evaluator,
    runs: Sequence[MeasuredRun],
    held_segments: Sequence[Segment],
    nominal_readings: Sequence[dict[str, FloatArray]],
    nominal_values: dict[str, float],
    ranking: Sequence[Entry],
    regimes: Sequence[dict[str, BoolArray]],
) -> dict[str, Any]:
    """Held-out traces for the report: measured, nominal, re-fitted, corrected by the best entry."""
    segment = held_segments[0]
    r, a, b = segment.run, segment.start, segment.stop
    refit = evaluator.run_readings(r, nominal_values)
    best = evaluator.run_readings(r, {**ranking[0].nominal, **ranking[0].params}) if ranking else None
    traces: dict[str, Any] = {
        "time_s": runs[r].time_s[a:b],
        "signals": {},
        "best": ranking[0].name if ranking else "",
    }
    for s in evaluator.signals:
        traces["signals"][s] = {
            "measured": runs[r].readings[s][a:b],
            "nominal": nominal_readings[r][s][a:b],
            "refit": refit[s][a:b],
            "corrected": best[s][a:b] if best is not None else None,
        }
    traces["regimes"] = {k: v[a:b] for k, v in regimes[r].items()}
    return traces


def replace_options(options: Options, **changes: Any) -> Options:
    return dataclasses.replace(options, **changes)


def combined(values: dict[str, float]) -> float:
    return combined_gap(values)
