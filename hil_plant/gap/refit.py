"""The diagnosis's second stage: the nominal re-fit, and the baseline it leaves.

The nominal drift parameters alone (``GapPlant.nominal``) are fitted on the fit windows: the gap
they close is drift, not a missing effect. A re-fitted value is kept only where it grows no signal's
held-out gap beyond the noise (``baseline``), else the config's stands. The model at the baseline's
values is then the reference every effect is screened and fitted against: its readings, its gap on
the fit windows, the screen's windows, and the fits' weights.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hil_plant.gap.baseline import Baseline, held_out_scorer, judge_refit
from hil_plant.gap.evaluate import Segment, Window
from hil_plant.gap.fit import fit
from hil_plant.gap.options import Options
from hil_plant.gap.plants import GapPlant
from hil_plant.gap.start import Start, config_values
from hil_plant.gap.windows import choose_windows, gap_energy, segment_gaps, set_gap_scale
from hil_plant.models.base import FloatArray
from hil_plant.progress import Stage


@dataclass
class Refit:
    """The nominal re-fit and the baseline it leaves."""

    fitted: dict[str, float]  # the re-fit as fitted
    baseline: Baseline  # what of it is kept, and why
    readings: list[dict[str, FloatArray]]  # the model's readings at the baseline's values
    gap_fit_before: dict[str, float]  # the config model's gap on the fit windows
    gap_fit_refit: dict[str, float]  # the baseline's gap on the fit windows
    screen_windows: list[Window]

    @property
    def values(self) -> dict[str, float]:
        """The drift parameters at the baseline's values: where every effect's fit starts."""
        return self.baseline.values


def refit_nominal(plant: GapPlant, start: Start, options: Options) -> Refit:
    """The second stage (module docstring)."""
    evaluator, runs, signals = start.evaluator, start.runs, start.signals
    with Stage("nominal re-fit", 1, options.quiet) as bar:
        fitted = fit(evaluator, start.windows, start.nominal_params, max_nfev=options.max_nfev)
        baseline = judge_refit(
            held_out_scorer(evaluator, start.held_segments, start.floors, start.regimes),
            config_values(start.nominal_params),
            fitted.values,
            start.floors,
        )
        bar.advance()
    readings = evaluator.set_reference(baseline.values)
    fit_data = [Segment(w.run, w.start, w.stop) for w in start.windows]
    refit_energy = gap_energy(runs, readings, signals)
    # The screen looks where the re-fitted gap is and where the config's was (half each): an
    # effect that the re-fit half-absorbed is still seen where it first showed. The fits keep the
    # re-fit's windows, which cover the fit data evenly and its largest gaps: on windows that chase
    # what the re-fit leaves, the loop's nominal parameters are free to drift into a missing
    # effect's part, which the held-out data then punishes.
    mixed = [
        0.5 * a / (float(np.sum(a)) or 1.0) + 0.5 * b / (float(np.sum(b)) or 1.0)
        for a, b in zip(refit_energy, start.energy, strict=True)
    ]
    budget = options.screen_budget_s if options.screen_budget_s is not None else plant.screen_budget_s
    screen_windows = choose_windows(runs, start.fit_segments, mixed, budget, options.window_s, plant.warmup_s)
    # effects are weighed against the gap the re-fit leaves on the fit windows
    set_gap_scale(evaluator, runs, readings, start.windows, signals)
    return Refit(
        fitted=dict(fitted.values),
        baseline=baseline,
        readings=readings,
        gap_fit_before=segment_gaps(runs, start.nominal_readings, fit_data, signals),
        gap_fit_refit=segment_gaps(runs, readings, fit_data, signals),
        screen_windows=screen_windows,
    )
