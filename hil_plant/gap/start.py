"""The diagnosis's first stage: what is compared, and the config's model on the recorded runs.

Before any fit: the readings compared (present in every run, not withheld, not an integral of
another), the held-out split and the fit windows (``windows``), the evaluator that simulates the
rig's gap plant on the runs, the regimes tagged on each run, the config model's gap (on the
held-out data and on all of it), and each signal's noise floor on the held-out data.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hil_plant.errors import DataError
from hil_plant.gap.data import MeasuredRun
from hil_plant.gap.effects import FitParam
from hil_plant.gap.evaluate import Evaluator, Segment, Window
from hil_plant.gap.metrics import noise_floor
from hil_plant.gap.options import Options
from hil_plant.gap.plants import GapPlant
from hil_plant.gap.regimes import BoolArray, tag_regimes
from hil_plant.gap.windows import choose_windows, gap_energy, segment_gaps, set_gap_scale, split
from hil_plant.models.base import FloatArray, ModelParams
from hil_plant.progress import Stage


@dataclass
class Start:
    """The runs as the config's model sees them, before any fit."""

    runs: Sequence[MeasuredRun]
    signals: list[str]
    fit_segments: list[Segment]
    held_segments: list[Segment]
    held_text: str  # where the held-out data is, in words
    evaluator: Evaluator
    nominal_params: tuple[FitParam, ...]  # the drift parameters the re-fit may move
    regimes: list[dict[str, BoolArray]]
    nominal_readings: list[dict[str, FloatArray]]  # the config model's readings on each run
    gap_before: dict[str, float]  # on the held-out data
    gap_before_all: dict[str, float]  # on all of the data
    energy: list[FloatArray]  # the config model's gap energy per sample (``windows.gap_energy``)
    windows: list[Window]  # the fit windows, where the config model's gap is
    floors: dict[str, float]  # each signal's noise floor on the held-out data


def config_values(params: Sequence[FitParam]) -> dict[str, float]:
    """The drift parameters at the config's values."""
    return {p.name: p.null for p in params}


def start(plant: GapPlant, params: ModelParams, runs: Sequence[MeasuredRun], options: Options) -> Start:
    """The first stage (module docstring); the fits are weighed by the config model's gap until the
    re-fit (``refit``) sets them again."""
    signals = compared_signals(plant, runs, options)
    if not signals:
        raise DataError(runs[0].path, "no reading left to compare after the withheld channels")
    fit_segments, held_segments, held_text = split(runs, options.held_out_fraction)
    # a run's first state comes from its first samples (pressures, speed, position), but never from
    # a withheld channel
    start_readings = [s for s in plant.model.output_names if s not in options.exclude_signals]
    evaluator = Evaluator(plant, params, runs, signals, start_readings=start_readings)
    nominal_params = plant.nominal_params(evaluator.params)
    regimes = [tag_regimes(run, plant.regimes) for run in runs]
    with Stage("nominal", len(runs), options.quiet) as bar:
        nominal_readings = evaluator.set_reference({})
        bar.advance(len(runs))
    whole = [Segment(r, 0, run.n) for r, run in enumerate(runs)]
    energy = gap_energy(runs, nominal_readings, signals)
    fit_budget = options.fit_budget_s if options.fit_budget_s is not None else plant.fit_budget_s
    # the fit windows follow the config model's gap; the nominal re-fit and every effect's fit use
    # them, and only the screen's (``refit``) follow the gap the re-fit leaves as well
    windows = choose_windows(runs, fit_segments, energy, fit_budget, options.window_s, plant.warmup_s)
    set_gap_scale(evaluator, runs, nominal_readings, windows, signals)
    return Start(
        runs=runs,
        signals=signals,
        fit_segments=fit_segments,
        held_segments=held_segments,
        held_text=held_text,
        evaluator=evaluator,
        nominal_params=nominal_params,
        regimes=regimes,
        nominal_readings=nominal_readings,
        gap_before=segment_gaps(runs, nominal_readings, held_segments, signals),
        gap_before_all=segment_gaps(runs, nominal_readings, whole, signals),
        energy=energy,
        windows=windows,
        floors=noise_floors(runs, held_segments, signals),
    )


def noise_floors(
    runs: Sequence[MeasuredRun], segments: Sequence[Segment], signals: Sequence[str]
) -> dict[str, float]:
    """Each signal's noise floor (``metrics.noise_floor``) over the segments taken together."""
    floors = {}
    for s in signals:
        measured = np.concatenate([runs[g.run].readings[s][g.start : g.stop] for g in segments])
        floors[s] = noise_floor(measured, name=s)
    return floors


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
