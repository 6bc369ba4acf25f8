"""Ranking the fitted candidates on held-out data, telling apart what the data can tell apart, and the
verdict.

Every fitted candidate (one effect, or a pair) is simulated on the held-out data (another run, or the
later part of the only run), which no fit has seen. Per signal: NRMSE; combined: the root mean square
over signals; the excess over the noise floor (``hil_plant.gap.metrics``). Then::

    shrink_pct         = 100 (gap_nominal - gap_after) / gap_nominal          (held-out, combined)
    closed_excess_pct  = 100 (excess_nominal - excess_after) / excess_nominal

An entry *qualifies* as the explanation when it closes at least ``explained_share`` of the excess
held-out gap, and at least ``min_closed`` of it in absolute terms (NRMSE: halving a gap that is
already at the level of model-form error is not finding an effect), and at least one of its
magnitudes lies beyond its tolerance (an effect within the ordinary parameter spread is not a
missing effect). Qualifying entries rank first, each group by held-out gap.

Indistinguishable: two entries near the top whose held-out gaps differ by less than a tenth of the
gap closed, and whose corrections to the model (their held-out readings minus the nominal ones)
correlate above 0.9: the data moves both the same way, so it cannot name one over the other.

Verdict: ``no_gap`` when every signal's held-out excess after the nominal re-fit is below
``no_gap_excess``; ``explained`` when the best entry qualifies; ``unexplained`` otherwise.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from hil_plant.gap.effects import FitParam
from hil_plant.gap.evaluate import Evaluator, Segment
from hil_plant.gap.metrics import combined_gap, excess, nrmse
from hil_plant.gap.regimes import REGIMES, BoolArray
from hil_plant.models.base import FloatArray


@dataclass
class HeldOut:
    """A candidate's error on the held-out data."""

    per_signal: dict[str, float]
    by_regime: dict[str, dict[str, float]]
    gap: float
    excess: float
    corrections: FloatArray  # stacked, range-normalised model readings on the held-out samples


@dataclass
class Entry:
    """One ranked candidate."""

    effects: tuple[str, ...]
    params: dict[str, float]
    ci: dict[str, tuple[float, float]]
    nominal: dict[str, float]
    held_out: HeldOut
    fit_cost: float
    fit_start_cost: float
    shrink_pct: float = 0.0
    closed_excess_pct: float = 0.0
    within_tolerance: bool = False
    qualifies: bool = False
    notes: list[str] = field(default_factory=list)

    @property
    def name(self) -> str:
        return "+".join(self.effects)


def held_out_score(
    evaluator: Evaluator,
    segments: Sequence[Segment],
    values: Mapping[str, float],
    floors: Mapping[str, float],
    regimes: Sequence[dict[str, BoolArray]],
) -> HeldOut:
    """NRMSE per signal and per regime on the held-out segments at ``values``."""
    per_signal: dict[str, float] = {}
    by_regime: dict[str, dict[str, float]] = {}
    vectors = []
    readings_by_run: dict[int, dict[str, FloatArray]] = {}
    for segment in segments:
        if segment.run not in readings_by_run:
            readings_by_run[segment.run] = evaluator.run_readings(segment.run, values)
    for s in evaluator.signals:
        measured = np.concatenate([evaluator.runs[g.run].readings[s][g.start : g.stop] for g in segments])
        model = np.concatenate([readings_by_run[g.run][s][g.start : g.stop] for g in segments])
        span = float(np.ptp(measured)) or 1.0
        per_signal[s] = nrmse(measured, model, span) if np.all(np.isfinite(model)) else math.inf
        vectors.append(np.where(np.isfinite(model), model, 0.0) / span)
        by_regime[s] = {}
        for regime in REGIMES:
            mask = np.concatenate([regimes[g.run][regime][g.start : g.stop] for g in segments])
            if np.count_nonzero(mask) >= 10 and np.all(np.isfinite(model[mask])):
                by_regime[s][regime] = nrmse(measured[mask], model[mask], span)
    gap = combined_gap(per_signal)
    exc = combined_gap({s: excess(v, floors.get(s, 0.0)) for s, v in per_signal.items()})
    return HeldOut(per_signal, by_regime, gap, exc, np.concatenate(vectors))


def within_tolerance(values: Mapping[str, float], params: Sequence[FitParam]) -> bool:
    """True when every magnitude of the effect stays within its tolerance of the null value."""
    magnitudes = [p for p in params if p.magnitude]
    if not magnitudes:
        return True
    return all(abs(values.get(p.name, p.null) - p.null) <= p.tolerance for p in magnitudes)


def finish(
    entry: Entry,
    nominal: HeldOut,
    explained_share: float,
    params: Sequence[FitParam],
    min_closed: float = 0.0,
) -> None:
    """Shrink, closed excess, tolerance and qualification of an entry against the nominal re-fit."""
    entry.shrink_pct = 100.0 * (nominal.gap - entry.held_out.gap) / nominal.gap if nominal.gap > 0 else 0.0
    if nominal.excess > 0.0:
        entry.closed_excess_pct = 100.0 * (nominal.excess - entry.held_out.excess) / nominal.excess
    entry.within_tolerance = within_tolerance(entry.params, params)
    closed = nominal.excess - entry.held_out.excess
    entry.qualifies = (
        not entry.within_tolerance
        and entry.closed_excess_pct >= 100.0 * explained_share
        and closed >= min_closed
    )


def correlation(a: FloatArray, b: FloatArray) -> float:
    """Correlation of two corrections (uncentred: a correction is a change, not a level)."""
    na = float(np.linalg.norm(a))
    nb = float(np.linalg.norm(b))
    if na == 0.0 or nb == 0.0:
        return 0.0
    return float(a @ b) / (na * nb)


def indistinguishable(entries: Sequence[Entry], nominal: HeldOut, top: int = 4) -> list[list[str]]:
    """Pairs of entries near the top that the held-out data cannot tell apart (module docstring)."""
    # rivals are single effects, or pairs that earned their place (parsimony)
    ranked = [e for e in ranking_order(entries) if len(e.effects) == 1 or e.qualifies][:top]
    if not ranked:
        return []
    closed = max(nominal.gap - ranked[0].held_out.gap, 0.0)
    pairs = []
    for i, a in enumerate(ranked):
        for b in ranked[i + 1 :]:
            if a.closed_excess_pct <= 0.0 or b.closed_excess_pct <= 0.0:
                continue
            if set(a.effects) <= set(b.effects) or set(b.effects) <= set(a.effects):
                continue  # a pair and one of its members: not two rival explanations
            if abs(a.held_out.gap - b.held_out.gap) > 0.1 * closed + 1e-12:
                continue
            da = a.held_out.corrections - nominal.corrections
            db = b.held_out.corrections - nominal.corrections
            if correlation(da, db) >= 0.9:
                pairs.append([a.name, b.name])
    return pairs


def verdict(
    entries: Sequence[Entry], nominal: HeldOut, floors: Mapping[str, float], no_gap_excess: float
) -> str:
    """``no_gap``, ``explained`` or ``unexplained`` (module docstring)."""
    if all(excess(v, floors.get(s, 0.0)) <= no_gap_excess for s, v in nominal.per_signal.items()):
        return "no_gap"
    if any(entry.qualifies for entry in entries):
        return "explained"
    return "unexplained"


def ranking_order(entries: Sequence[Entry]) -> list[Entry]:
    """Entries that qualify first, each group by held-out gap."""
    return sorted(entries, key=lambda e: (not e.qualifies, e.held_out.gap))
