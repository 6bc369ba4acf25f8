"""The diagnosis's last stage: every fit ranked on held-out data, the verdict, and what it leaves.

The fits are ordered and the verdict given by ``rank``; where there is a gap, the entries the data
cannot tell apart are named, where nothing explains it the most likely effect is (``rank.most_likely``),
and the model-form floor is found: per signal and regime, the held-out
gap the explanation leaves (or the baseline, with none) above ``Options.no_gap_excess``. The report's
held-out traces are simulated here too: measured, config model, baseline, and the best entry.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from hil_plant.gap.data import MeasuredRun
from hil_plant.gap.evaluate import Evaluator, Segment
from hil_plant.gap.options import Options
from hil_plant.gap.rank import (
    Entry,
    HeldOut,
    Likely,
    indistinguishable,
    most_likely,
    ranking_order,
    remainder,
    verdict,
)
from hil_plant.gap.refit import Refit
from hil_plant.gap.regimes import BoolArray
from hil_plant.gap.start import Start
from hil_plant.models.base import FloatArray


@dataclass
class Conclusion:
    """The ranking, the verdict, and what the report shows of them."""

    ranking: list[Entry]
    verdict: str
    indistinguishable: list[list[str]]
    model_floor: list[dict[str, Any]]  # ``model_floor``
    traces: dict[str, Any]  # ``held_out_traces``
    likely: Likely | None = None  # ``rank.most_likely``


def conclude(start: Start, refit: Refit, entries: Sequence[Entry], options: Options) -> Conclusion:
    """The last stage (module docstring)."""
    held = refit.baseline.held
    ranking = ranking_order(entries)
    result = verdict(ranking, held, start.floors, options.no_gap_excess)
    gap = result != "no_gap"
    pairs = indistinguishable(ranking, held) if gap else []
    return Conclusion(
        ranking=ranking,
        verdict=result,
        indistinguishable=pairs,
        model_floor=model_floor(ranking, held, options.no_gap_excess) if gap else [],
        traces=held_out_traces(
            start.evaluator, start.runs, start.held_segments, start.nominal_readings, refit.values, ranking,
            start.regimes,
        ),
        likely=most_likely(ranking, result, pairs, held, options.min_closed_excess),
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


def held_out_traces(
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
