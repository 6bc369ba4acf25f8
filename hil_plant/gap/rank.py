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

Where an entry acts: the held-out data cut by signal and by regime (the exclusive partition of
``regimes``), each cell's energy its time share times its excess squared (``E = t_r exc_sr^2``; a
signal's cells add up to its excess squared). An entry *acts* in a cell where it closes at least
``ACTS_SHARE`` of that cell's energy; ``closed_where_acts_pct`` is the energy it closes there over the
energy there. A model-form error in one regime (a cell no effect touches) then does not hide an
effect that acts in another. An entry *partly qualifies* when it does not qualify, none of its
magnitudes is within tolerance, it closes ``explained_share`` of the energy where it acts and at
least ``min_closed`` (as a combined NRMSE) and, on one signal at least, more than ``no_gap_excess``
(its part would have been a gap on its own), it adds elsewhere at most ``ACTS_SHARE`` of the
energy it closes, and most of what it leaves above ``no_gap_excess`` lives
in cells where it does not act: the remainder is elsewhere, and is named (``remainder_cells``).

An entry has a *size* (``Entry.sized``) when at least one of its magnitudes is held away from its
null by the data: its fitted value is not the null, and its 95 % interval does not hold the null
(``holds_null``; an interval as wide as the range searched says nothing, and the value decides).
Where it neither qualifies nor partly qualifies, an entry without one explains nothing: what it
closes is its nominal parameters' re-fit, fitted beside it; it cannot be the most likely effect, and
it ranks after every such entry with a size. It may still qualify or partly qualify: the held-out
data judge that, and the linearised interval of a magnitude whose shapes trade off with it (a
hysteresis's yield force beside its shape exponents) reaches the null where the held-out data show
the effect plainly; the story then says its size is not identified.

Verdict: ``no_gap`` when every signal's held-out excess after the nominal re-fit is below
``no_gap_excess``; ``explained`` when the best entry qualifies; ``partly_explained`` when none
qualifies but one partly qualifies; ``unexplained`` otherwise.

Most likely (``most_likely``): where the verdict is ``unexplained``, the entry ranked first is named
as the most likely effect, in a form the library does not have, when it closes much of the gap:
at least ``LIKELY_SHARE`` of the excess held-out gap and ``min_closed`` of it in absolute terms,
with a size beyond its tolerance, and at least ``LIKELY_LEAD_PCT`` points more than any other
entry (the others, those without a size among them, show what the nominal parameters re-fitted
beside any effect close), and the data can tell it from each of them (``indistinguishable``).
What it leaves is its own: the share of the excess it does not close, and the cells
(signal, regime) where that remainder stands above ``no_gap_excess``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from hil_plant.gap.effects import FitParam
from hil_plant.gap.evaluate import Evaluator, Segment
from hil_plant.gap.metrics import combined_gap, excess, nrmse, signal_range
from hil_plant.gap.regimes import REGIMES, BoolArray, exclusive_regimes
from hil_plant.gap.serialise import derived, json_field
from hil_plant.models.base import FloatArray

ACTS_SHARE = 0.25
VERDICTS = ("no_gap", "explained", "partly_explained", "unexplained")
#: The share of the excess held-out gap the first entry must close to be named the most likely
#: effect (``most_likely``): half is an explanation (``Options.explained_share``); a quarter is
#: what a real effect in another law than the library's still closes where the library's form of
#: it is right in kind (its sign, its regime, its signals) and wrong in shape, and more than the
#: nominal parameters re-fitted beside a wrong effect close (a few percent to a fifth)
LIKELY_SHARE = 0.25
#: Points of the excess held-out gap by which the most likely effect must close more than any other
#: entry: an effect that leads the next by less is one of several the data leave open, as a pair
#: must beat its better single by ``Options.pair_margin_pct``, the same ten points
LIKELY_LEAD_PCT = 10.0


@dataclass
class HeldOut:
    """A candidate's error on the held-out data."""

    per_signal: dict[str, float]
    by_regime: dict[str, dict[str, float]]
    gap: float
    excess: float
    corrections: FloatArray  # stacked, range-normalised model readings on the held-out samples
    # by signal and regime of the exclusive partition: the excess over the noise floor (NRMSE on
    # the whole signal's span), and each regime's share of the held-out time
    cell_excess: dict[str, dict[str, float]] = field(default_factory=dict)
    time_share: dict[str, float] = field(default_factory=dict)

    def energy(self) -> dict[tuple[str, str], float]:
        """(signal, regime) -> time share times excess squared (module docstring)."""
        return {
            (s, r): self.time_share.get(r, 0.0) * e * e
            for s, by in self.cell_excess.items()
            for r, e in by.items()
        }


@dataclass
class Entry:
    """One ranked candidate; its fields in the order diagnosis.json writes them (``serialise``)."""

    _effect: None = field(
        default=None, init=False, repr=False, metadata=derived(lambda e: e.name, key="effect")
    )
    effects: tuple[str, ...]
    params: dict[str, float]
    # the 95 % intervals; the JSON gives those of the effect's parameters, not of the nominal ones
    ci: dict[str, tuple[float, float]] = field(
        metadata=json_field(key="params_ci", view=lambda e: {k: v for k, v in e.ci.items() if k in e.params})
    )
    nominal: dict[str, float] = field(metadata=json_field(key="nominal_params"))
    held_out: HeldOut = field(metadata=json_field(omit=True))
    fit_cost: float = field(metadata=json_field(omit=True))
    fit_start_cost: float = field(metadata=json_field(omit=True))
    _gap_after: None = field(
        default=None,
        init=False,
        repr=False,
        metadata=derived(lambda e: e.held_out.per_signal, key="gap_after"),
    )
    _gap_after_by_regime: None = field(
        default=None,
        init=False,
        repr=False,
        metadata=derived(lambda e: e.held_out.by_regime, key="gap_after_by_regime"),
    )
    shrink_pct: float = 0.0
    closed_excess_pct: float = 0.0
    # per signal, 100 (gap_nominal - gap_after) / gap_nominal (NaN where the nominal gap is none)
    shrink_by_signal_pct: dict[str, float] = field(default_factory=dict)
    _held_out: None = field(
        default=None, init=False, repr=False, metadata=derived(lambda e: True, key="held_out")
    )  # every figure of an entry is held-out
    within_tolerance: bool = False
    qualifies: bool = False
    partly: bool = False
    acts_in: list[tuple[str, str]] = field(default_factory=list)  # (signal, regime) cells
    closed_where_acts_pct: float = 0.0
    # left above no_gap_excess
    remainder_cells: list[tuple[str, str]] = field(default_factory=list, metadata=json_field(key="remainder"))
    notes: list[str] = field(default_factory=list)
    # the energy closed where it acts, as a combined NRMSE
    closed_where_acts: float = field(default=0.0, metadata=json_field(omit=True))
    # the most it closes on one signal where it acts, NRMSE
    closed_where_acts_signal: float = field(default=0.0, metadata=json_field(omit=True))
    closed_energy: float = field(default=0.0, metadata=json_field(omit=True))  # closed where it acts
    worse_elsewhere: float = field(default=0.0, metadata=json_field(omit=True))  # added where it does not
    # its fit stopped on the evaluation budget, still descending
    fit_budget_spent: bool = field(default=False, metadata=json_field(omit=True))
    # a magnitude held away from its null by the data (module docstring; set by ``finish``)
    sized: bool = field(default=True, metadata=json_field(key="size_beyond_null"))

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
    cell_excess: dict[str, dict[str, float]] = {}
    partition = {
        g.run: exclusive_regimes({k: v[g.start : g.stop] for k, v in regimes[g.run].items()})
        for g in segments
    }
    n_held = sum(g.stop - g.start for g in segments)
    time_share = {
        regime: sum(int(np.count_nonzero(partition[g.run][regime])) for g in segments) / max(n_held, 1)
        for regime in REGIMES
    }
    readings_by_run: dict[int, dict[str, FloatArray]] = {}
    for segment in segments:
        if segment.run not in readings_by_run:
            readings_by_run[segment.run] = evaluator.run_readings(segment.run, values)
    for s in evaluator.signals:
        measured = np.concatenate([evaluator.runs[g.run].readings[s][g.start : g.stop] for g in segments])
        model = np.concatenate([readings_by_run[g.run][s][g.start : g.stop] for g in segments])
        span = signal_range(measured, s)
        per_signal[s] = nrmse(measured, model, span) if np.all(np.isfinite(model)) else math.inf
        vectors.append(np.where(np.isfinite(model), model, 0.0) / span)
        by_regime[s] = {}
        for regime in REGIMES:
            mask = np.concatenate([regimes[g.run][regime][g.start : g.stop] for g in segments])
            if np.count_nonzero(mask) >= 10 and np.all(np.isfinite(model[mask])):
                by_regime[s][regime] = nrmse(measured[mask], model[mask], span)
        cell_excess[s] = {}
        for regime in REGIMES:
            mask = np.concatenate([partition[g.run][regime] for g in segments])
            if not np.any(mask):
                continue
            gap_r = nrmse(measured[mask], model[mask], span) if np.all(np.isfinite(model[mask])) else math.inf
            cell_excess[s][regime] = excess(gap_r, floors.get(s, 0.0))
    gap = combined_gap(per_signal)
    exc = combined_gap({s: excess(v, floors.get(s, 0.0)) for s, v in per_signal.items()})
    return HeldOut(per_signal, by_regime, gap, exc, np.concatenate(vectors), cell_excess, time_share)


def within_tolerance(values: Mapping[str, float], params: Sequence[FitParam]) -> bool:
    """True when every magnitude of the effect stays within its tolerance of the null value."""
    magnitudes = [p for p in params if p.magnitude]
    if not magnitudes:
        return True
    return all(abs(values.get(p.name, p.null) - p.null) <= p.tolerance for p in magnitudes)


def informative(low: float, high: float, search: tuple[float, float]) -> bool:
    """Whether an interval says anything: it is finite and narrower than the whole range the fit
    searched (``search``). One that spans it is the linearised covariance of a cost the parameter
    does not move at the optimum (a stick-slip fit's steps), not a measure of the data's doubt."""
    if not (math.isfinite(low) and math.isfinite(high)):
        return False
    lowest, highest = search
    return not (low <= lowest * (1 + 1e-6) + 1e-300 and high >= highest * (1 - 1e-6))


def holds_null(low: float, high: float, null: float, search: tuple[float, float]) -> bool:
    """True when the interval ``[low, high]`` of a magnitude says something (``informative``) and
    holds its null, or reaches the end of the range the fit searches (``search``) that lies towards
    a null outside it (an inertance searched from 1e6 kg/m^4 up, whose null is 0): the data would
    take the effect away as readily as keep it."""
    if not informative(low, high, search):
        return False
    lowest, highest = search
    if null < lowest:
        return low <= lowest
    if null > highest:
        return high >= highest
    return low <= null <= high


def has_size(
    values: Mapping[str, float], ci: Mapping[str, tuple[float, float]], params: Sequence[FitParam]
) -> bool:
    """True when at least one magnitude of the effect is held away from its null: its fitted value
    is not the null and its 95 % interval does not hold it (``holds_null``; an interval that says
    nothing leaves the value to decide). An effect without magnitudes has none to hold away
    (``within_tolerance`` keeps such an effect from explaining)."""
    for p in params:
        if not p.magnitude or p.name not in values:
            continue
        value = values[p.name]
        low, high = ci.get(p.name, (math.nan, math.nan))
        if value != p.null and not holds_null(low, high, p.null, (p.low, p.high)):
            return True
    return not any(p.magnitude for p in params)


def remainder(held: HeldOut, no_gap_excess: float) -> list[tuple[str, str]]:
    """The cells whose excess is above ``no_gap_excess``, largest energy first."""
    energy = held.energy()
    cells = [(s, r) for s, by in held.cell_excess.items() for r, e in by.items() if not e <= no_gap_excess]
    return sorted(cells, key=lambda c: -energy[c])


def where_it_acts(entry: Entry, nominal: HeldOut, no_gap_excess: float) -> None:
    """The cells an entry acts in, what it closes there, and the remainder it leaves (module
    docstring)."""
    before = nominal.energy()
    after = entry.held_out.energy()
    acts = [c for c, e0 in before.items() if e0 > 0.0 and e0 - after.get(c, 0.0) >= ACTS_SHARE * e0]
    entry.acts_in = sorted(acts, key=lambda c: -(before[c] - after.get(c, 0.0)))
    there = sum(before[c] for c in acts)
    closed = sum(before[c] - after.get(c, 0.0) for c in acts)
    entry.closed_where_acts_pct = 100.0 * closed / there if there > 0.0 else 0.0
    # as a combined NRMSE: the root of the closed energy over the number of signals, as
    # ``combined_gap`` averages
    entry.closed_where_acts = math.sqrt(max(closed, 0.0) / max(len(nominal.per_signal), 1))
    entry.remainder_cells = remainder(entry.held_out, no_gap_excess)
    by_signal: dict[str, float] = {}
    for c in acts:
        by_signal[c[0]] = by_signal.get(c[0], 0.0) + before[c] - after.get(c, 0.0)
    entry.closed_where_acts_signal = math.sqrt(max(max(by_signal.values(), default=0.0), 0.0))
    # what it makes worse where it does not act (a calibration fitted to one regime spoils others)
    entry.worse_elsewhere = sum(max(after.get(c, 0.0) - e0, 0.0) for c, e0 in before.items() if c not in acts)
    entry.closed_energy = closed


def finish(
    entry: Entry,
    nominal: HeldOut,
    explained_share: float,
    params: Sequence[FitParam],
    min_closed: float = 0.0,
    no_gap_excess: float | None = None,
) -> None:
    """Shrink, closed excess, tolerance and qualification of an entry against the nominal re-fit;
    with ``no_gap_excess``, where it acts and whether it partly qualifies (module docstring)."""
    entry.shrink_pct = 100.0 * (nominal.gap - entry.held_out.gap) / nominal.gap if nominal.gap > 0 else 0.0
    if nominal.excess > 0.0:
        entry.closed_excess_pct = 100.0 * (nominal.excess - entry.held_out.excess) / nominal.excess
    entry.shrink_by_signal_pct = {
        s: 100.0 * (nominal.per_signal[s] - v) / nominal.per_signal[s]
        if nominal.per_signal.get(s, 0.0) > 0
        else math.nan
        for s, v in entry.held_out.per_signal.items()
    }
    entry.within_tolerance = within_tolerance(entry.params, params)
    entry.sized = has_size(entry.params, entry.ci, params)
    closed = nominal.excess - entry.held_out.excess
    entry.qualifies = (
        not entry.within_tolerance
        and entry.closed_excess_pct >= 100.0 * explained_share
        and closed >= min_closed
    )
    if no_gap_excess is None:
        return
    where_it_acts(entry, nominal, no_gap_excess)
    after = entry.held_out.energy()
    left = sum(after[c] for c in entry.remainder_cells)
    elsewhere = sum(after[c] for c in entry.remainder_cells if c not in entry.acts_in)
    entry.partly = (
        not entry.qualifies
        and not entry.within_tolerance
        and entry.closed_where_acts_pct >= 100.0 * explained_share
        and entry.closed_where_acts >= min_closed
        and entry.closed_where_acts_signal > no_gap_excess
        and entry.worse_elsewhere <= ACTS_SHARE * entry.closed_energy
        and bool(entry.remainder_cells)
        and elsewhere >= 0.5 * left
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
    """One of ``VERDICTS`` (module docstring)."""
    if all(excess(v, floors.get(s, 0.0)) <= no_gap_excess for s, v in nominal.per_signal.items()):
        return "no_gap"
    if any(entry.qualifies for entry in entries):
        return "explained"
    if any(entry.partly for entry in entries):
        return "partly_explained"
    return "unexplained"


def ranking_order(entries: Sequence[Entry]) -> list[Entry]:
    """Entries that qualify first, by held-out gap; then those that partly qualify, by what they
    close where they act; then the rest with a size beyond their null, then those without (they
    explain nothing: module docstring), each by held-out gap, single effects before pairs.

    A pair that neither qualifies nor partly qualifies has not earned its place (``judge_pair``:
    a transducer's gain and offset beside an effect soak up a little of what any model leaves, so
    such a pair is nearly always a shade lower on held-out data than its effect alone); where
    nothing explains the gap, the lead a report names is a single effect, not that pair."""

    def key(e: Entry) -> tuple[int, int, float]:
        if e.qualifies:
            return (0, 0, e.held_out.gap)
        if e.partly:
            return (1, 0, -e.closed_where_acts)
        return (2 if e.sized else 3, 0 if len(e.effects) == 1 else 1, e.held_out.gap)

    return sorted(entries, key=key)


CALIBRATION = "sensor_bias_gain"


def calibrated_signals(entry: Entry) -> list[str]:
    """The signals whose transducer calibration an entry moves (``gain:<s>``, ``bias:<s>``)."""
    found = []
    for name, value in entry.params.items():
        kind, _, signal = name.partition(":")
        null = 1.0 if kind == "gain" else 0.0
        if kind in ("gain", "bias") and value != null and signal not in found:
            found.append(signal)
    return found


def calibration_pair_earns(
    pair: Entry, single: Entry, floors: Mapping[str, float], margin_pct: float, min_closed: float
) -> str:
    """Empty when a pair holding ``sensor_bias_gain`` beats the best single effect clearly on the
    held-out data in the signals the calibration touches, else why not.

    A gain and an offset per transducer soak up whatever a model leaves on that signal, so on those
    signals the pair must leave at most ``1 - margin_pct / 100`` of the single's excess, and close at
    least ``min_closed`` more of it (NRMSE)."""
    touched = calibrated_signals(pair)
    if CALIBRATION not in pair.effects or not touched:
        return ""

    def left(entry: Entry) -> float:
        return combined_gap({s: excess(entry.held_out.per_signal[s], floors.get(s, 0.0)) for s in touched})

    with_pair, with_single = left(pair), left(single)
    if with_pair <= (1.0 - margin_pct / 100.0) * with_single and with_single - with_pair >= min_closed:
        return ""
    return (
        f"a calibration pair must beat the best single effect ({single.name}) clearly on "
        f"{', '.join(touched)}: it leaves {100 * with_pair:.2f} % against {100 * with_single:.2f} % "
        f"NRMSE above the noise there; {single.name} stands"
    )


@dataclass
class LeftCell:
    """One cell (signal, regime) where the most likely effect leaves the gap above ``no_gap_excess``."""

    signal: str
    regime: str
    excess: float  # NRMSE above the noise floor it leaves there, on the signal's whole span
    share_of_left: float  # of the energy (time share times excess squared) it leaves in such cells


@dataclass
class Likely:
    """The most likely effect, in a form the library does not have (module docstring): figures of its
    own entry, held-out."""

    effect: str
    closes_pct: float  # of the excess held-out gap (``Entry.closed_excess_pct``)
    leaves_pct: float  # the rest of it
    leaves: list[LeftCell]  # where the rest stands above ``no_gap_excess``, largest first
    next_effect: str | None  # the other effect that closes most
    lead_pct: float  # points of the excess it closes beyond that one


def closes_much(entry: Entry) -> bool:
    """Whether an entry that does not explain the gap closes much of it: at least ``LIKELY_SHARE``
    of the excess held-out gap, with a size beyond its null and its tolerance."""
    return (
        not (entry.qualifies or entry.partly or entry.within_tolerance)
        and entry.sized
        and entry.closed_excess_pct >= 100.0 * LIKELY_SHARE
    )


def strongest_rival(ranking: Sequence[Entry]) -> Entry | None:
    """The single effect other than the first-ranked entry's that closes the most of the excess
    held-out gap, with or without a size (what the nominal parameters re-fitted beside an effect
    close counts against the first entry's lead too)."""
    if not ranking:
        return None
    first = ranking[0]
    rivals = [e for e in ranking[1:] if len(e.effects) == 1 and e.effects != first.effects]
    return max(rivals, key=lambda e: e.closed_excess_pct, default=None)


def most_likely(
    ranking: Sequence[Entry],
    result: str,
    pairs: Sequence[Sequence[str]],
    nominal: HeldOut,
    min_closed: float,
) -> Likely | None:
    """The most likely effect where nothing explains the gap, or None (module docstring); ``ranking``
    in ``ranking_order``, ``pairs`` what ``indistinguishable`` found."""
    if result != "unexplained" or not ranking:
        return None
    first = ranking[0]
    closed = nominal.excess - first.held_out.excess
    if not closes_much(first) or closed < min_closed:
        return None
    rival = strongest_rival(ranking)
    lead = first.closed_excess_pct - (rival.closed_excess_pct if rival is not None else 0.0)
    if lead < LIKELY_LEAD_PCT or any(first.name in pair for pair in pairs):
        return None
    energy = first.held_out.energy()
    total = sum(energy[c] for c in first.remainder_cells) or 1.0
    leaves = [
        LeftCell(s, r, first.held_out.cell_excess[s][r], energy[(s, r)] / total)
        for s, r in first.remainder_cells
    ]
    return Likely(
        first.name,
        first.closed_excess_pct,
        100.0 - first.closed_excess_pct,
        leaves,
        rival.name if rival is not None else None,
        lead,
    )
