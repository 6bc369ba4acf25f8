"""The sim-to-real gap diagnosis on recorded runs: its stages, one after the other (``diagnose``).

Stages (each a module of ``hil_plant.gap``)::

    start      what is compared, the held-out data (the last run when there are several, else the
               later ``held_out_fraction`` of the only run: the fit never sees it), the config's
               model on every run, the fit windows where its gap is largest plus stretches spread
               evenly, and the noise floors (``start``, ``windows``)
    re-fit     the nominal drift parameters alone: the gap they close is drift, not a missing
               effect; a re-fitted value is kept only where it grows no signal's held-out gap
               beyond the noise, else the config's stands (``refit``, ``baseline``)
    localise   where the baseline's gap lives: by signal, regime, time and frequency (``localise``)
    screen     every effect of the library scored by linearised sensitivity (``screening``)
    fit        the ``top_k`` most promising effects fitted with the nominal parameters free
               (``fits``, on processes or a Dask cluster through ``fanout``)
    pairs      unless the best single leaves no gap, two effects present together (``pairs``)
    rank       every fit scored on the held-out data, by signal and regime; the verdict, and the
               model-form floor: where a gap lives that the explanation leaves (``conclusion``)

All gaps are NRMSE (``metrics``). The held-out figures are what the ranking and the verdict use.
The result is a ``Diagnosis`` (``result``).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

from hil_plant.gap.conclusion import Conclusion, conclude
from hil_plant.gap.data import MeasuredRun
from hil_plant.gap.evaluate import Evaluator
from hil_plant.gap.fits import Fits
from hil_plant.gap.localise import SignalLocation, localise, time_shares, where_it_lives
from hil_plant.gap.options import Options
from hil_plant.gap.pairs import fit_pairs
from hil_plant.gap.plants import GapPlant
from hil_plant.gap.rank import Entry
from hil_plant.gap.refit import Refit, refit_nominal
from hil_plant.gap.regimes import exclusive_regimes
from hil_plant.gap.result import Diagnosis
from hil_plant.gap.screen import Candidate
from hil_plant.gap.screening import gap_present, library, record_windows, screen_library
from hil_plant.gap.start import Start, config_values, not_compared, start
from hil_plant.models.base import ModelParams


class _Laps:
    """Wall time per stage: each call books the time since the last one to its stage."""

    def __init__(self) -> None:
        self.timings: dict[str, float] = {}
        self._clock = time.perf_counter()

    def __call__(self, stage: str) -> None:
        now = time.perf_counter()
        self.timings[stage] = self.timings.get(stage, 0.0) + now - self._clock
        self._clock = now


def diagnose(
    plant: GapPlant,
    params: ModelParams,
    runs: Sequence[MeasuredRun],
    options: Options | None = None,
    config_path: str = "",
) -> Diagnosis:
    """Run the whole diagnosis (module docstring) on recorded runs."""
    options = options or Options()
    lap = _Laps()
    begun = start(plant, params, runs, options)
    lap("nominal")
    refit = refit_nominal(plant, begun, options)
    lap("nominal re-fit")
    held = refit.baseline.held
    locations = localise(runs, refit.readings, begun.regimes, begun.signals, plant.model.input_names)
    where, stretches = where_it_lives(runs, begun.regimes, locations, held.per_signal, begun.signals)
    lap("localise")
    effects = library(plant, begun.evaluator, options)
    record = record_windows(plant, begun)
    candidates = screen_library(begun, refit, effects, record, options)
    lap("screen")
    entries: list[Entry] = []
    if gap_present(held, begun.floors, options.no_gap_excess):
        fits = Fits(
            begun.evaluator, begun.windows, begun.nominal_params, begun.held_segments, begun.floors,
            begun.regimes, options, held,
        )  # fmt: skip
        by_id = {e.effect_id: e for e in effects}  # each effect as it was fitted
        entries = fits.singles(candidates, by_id, refit.values)
        lap("fit")
        singles = sorted((e for e in entries if e.closed_excess_pct > 0.0), key=lambda e: e.held_out.gap)
        entries += fit_pairs(fits, singles, by_id, effects, refit.values, refit.screen_windows, record)
        lap("pairs")
    conclusion = conclude(begun, refit, entries, options)
    lap("rank")
    return _result(plant, runs, options, config_path, begun, refit, locations, where, stretches,
                   candidates, conclusion, lap.timings)  # fmt: skip


def _result(
    plant: GapPlant,
    runs: Sequence[MeasuredRun],
    options: Options,
    config_path: str,
    begun: Start,
    refit: Refit,
    locations: list[SignalLocation],
    where: list[dict[str, Any]],
    stretches: list[dict[str, Any]],
    candidates: list[Candidate],
    conclusion: Conclusion,
    timings: dict[str, float],
) -> Diagnosis:
    """The stages' findings as one ``Diagnosis``."""
    baseline = refit.baseline
    return Diagnosis(
        plant=plant.name,
        config=config_path,
        runs=[run.path for run in runs],
        signals=begun.signals,
        withheld=[s for s in options.exclude_signals if all(s in run.readings for run in runs)],
        held_out=begun.held_text,
        gap_before=begun.gap_before,
        gap_before_all=begun.gap_before_all,
        nominal_refit={k: baseline.values[k] for k in refit.fitted},
        nominal_config=config_values(begun.nominal_params),
        gap_nominal_refit=baseline.held.per_signal,
        refit_kept=baseline.kept,
        refit_fitted=refit.fitted,
        refit_moves=baseline.moves,
        refit_held_out={
            "config": dict(baseline.config.per_signal),
            "refit": dict(baseline.refit.per_signal),
            "baseline": dict(baseline.held.per_signal),
        },
        floors=begun.floors,
        fit_windows_s=sum(w.stop - w.start for w in begun.windows) * runs[0].dt_s,
        gap_fit_before=refit.gap_fit_before,
        gap_fit_refit=refit.gap_fit_refit,
        not_compared=not_compared(plant, runs, begun.signals, options),
        where=where,
        stretches=stretches,
        regime_time=time_shares(runs, begun.regimes),
        regime_time_exclusive=time_shares(runs, [exclusive_regimes(tags) for tags in begun.regimes]),
        screen=candidates,
        ranking=conclusion.ranking,
        verdict=conclusion.verdict,
        likely=conclusion.likely,
        model_floor=conclusion.model_floor,
        indistinguishable=conclusion.indistinguishable,
        not_applicable=dict(plant.not_applicable),
        timings=timings,
        frames_simulated=begun.evaluator.simulations,
        notes=_notes(plant, runs, begun.evaluator),
        locations=locations,
        nominal_held_out=baseline.held,
        traces=conclusion.traces,
    )


def _notes(plant: GapPlant, runs: Sequence[MeasuredRun], evaluator: Evaluator) -> list[str]:
    """The runs' own notes, and one where the log is slower than the fits' step."""
    notes = [note for run in runs for note in run.notes]
    slowest = max(run.dt_s for run in runs)
    substeps = evaluator.substeps_for(slowest)
    if substeps > 1:
        notes.append(
            f"logged every {slowest * 1e3:g} ms, slower than the fits' {plant.fit_step_s * 1e3:g} ms"
            f" step: integrated in {substeps} sub-steps per sample, each"
            " interval driven by the mean of the inputs either side, and a command's step placed"
            " within its sample where the readings' response puts it; the transients after steps"
            " may carry a gap of that estimate alone"
        )
    return notes
