"""The diagnosis's third stage: which effects of the library to fit.

Every effect the rig carries, and the two that act on its readings alone (a transducer's gain and
offset, a delay), is scored by linearised sensitivity (``screen``) on the screen's windows, against
the baseline the re-fit left. An effect that can remove at least ``SCREEN_MIN_EXPLAINED`` of that gap
is worth fitting.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence

import numpy as np

from hil_plant.gap.effects import PlantEffect, output_effect
from hil_plant.gap.evaluate import Evaluator, Window
from hil_plant.gap.metrics import excess
from hil_plant.gap.options import Options
from hil_plant.gap.plants import GapPlant
from hil_plant.gap.rank import HeldOut
from hil_plant.gap.refit import Refit
from hil_plant.gap.screen import Candidate, screen
from hil_plant.gap.start import Start
from hil_plant.progress import Stage

#: The share of the screen windows' gap an effect must be able to remove to be fitted at all.
SCREEN_MIN_EXPLAINED = 0.02


def library(plant: GapPlant, evaluator: Evaluator, options: Options) -> list[PlantEffect]:
    """The effects to screen: the plant's, and the transducers' delay, gain and offset on every
    compared reading (``Options.effects`` picks among them)."""
    found = list(plant.effects.values())
    dt = evaluator.runs[0].dt_s
    spans = {s: float(np.mean([sp[s] for sp in evaluator.spans])) for s in evaluator.signals}
    for effect_id in ("sensor_delay", "sensor_bias_gain"):
        found.append(output_effect(effect_id, evaluator.signals, spans, dt))
    if options.effects is not None:
        found = [e for e in found if e.effect_id in options.effects]
    return found


def record_windows(plant: GapPlant, start: Start) -> list[Window]:
    """The whole fit data, past each segment's warm-up: where the screen refines spectral lines."""
    warm = [round(plant.warmup_s / start.runs[g.run].dt_s) for g in start.fit_segments]
    return [
        Window(g.run, g.start + w, g.stop, g.start)
        for g, w in zip(start.fit_segments, warm, strict=True)
        if g.stop - g.start > w
    ]


def gap_present(held: HeldOut, floors: Mapping[str, float], no_gap_excess: float) -> bool:
    """Whether some signal's held-out gap stands above its noise floor by more than ``no_gap_excess``."""
    return not all(excess(v, floors[s]) <= no_gap_excess for s, v in held.per_signal.items())


def worth_fitting(candidates: Sequence[Candidate]) -> list[Candidate]:
    """The candidates that can remove enough of the gap to be fitted, most promising first."""
    return [c for c in candidates if c.explained > SCREEN_MIN_EXPLAINED]


def screen_library(
    start: Start,
    refit: Refit,
    effects: Sequence[PlantEffect],
    record: Sequence[Window],
    options: Options,
) -> list[Candidate]:
    """Every effect screened (module docstring), most promising first.

    The screen lets the nominal parameters re-adjust, linearised, on its few seconds of windows;
    there they can mimic an effect that the re-fit on the whole fit data did not take (a pressure
    transducer's gain and offset, which the supply setting and the flow gain reproduce on one short
    window of a log from rest, would leave the gap to the screen as explained by drift). A gap that
    the re-fit left, with nothing worth fitting, is screened again with the nominal parameters held.
    """
    evaluator, nominal = start.evaluator, start.nominal_params
    with Stage("screen", len(effects), options.quiet) as bar:
        candidates = screen(
            evaluator, refit.screen_windows, nominal, refit.values, effects, bar.advance, record
        )
    if gap_present(refit.baseline.held, start.floors, options.no_gap_excess) and not worth_fitting(
        candidates
    ):
        with Stage("screen (nominal held)", len(effects), options.quiet) as bar:
            candidates = screen(
                evaluator, refit.screen_windows, nominal, refit.values, effects, bar.advance, record,
                hold_nominal=True,
            )  # fmt: skip
    return candidates


def restricted(effect: PlantEffect, candidate: Candidate) -> PlantEffect:
    """The effect with only the parameters the screen chose (one transducer's gain and offset)."""
    if not candidate.only:
        return effect
    return dataclasses.replace(effect, params=tuple(p for p in effect.params if p.name in candidate.only))
