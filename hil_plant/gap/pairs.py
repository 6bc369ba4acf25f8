"""The diagnosis's fifth stage: two effects present together.

Unless the best single effect leaves no gap, pairs are fitted: the best ``Options.pair_from``
singles two by two, and the best single with the ``Options.second_from`` effects that a second
screen finds in the gap it leaves (forward selection: a weaker second effect hides behind the first
in the first screen, e.g. a supply droop behind a five-fold leakage). A pair stands only where it
beats its better single clearly and needs both of its members (``judge_pair``).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

from hil_plant.gap.effects import FitParam, PlantEffect
from hil_plant.gap.evaluate import Window
from hil_plant.gap.fits import Fits
from hil_plant.gap.metrics import excess
from hil_plant.gap.rank import Entry, calibration_pair_earns
from hil_plant.gap.screen import screen
from hil_plant.gap.screening import restricted, worth_fitting
from hil_plant.progress import Stage

#: A pair to fit: its members, the values its fit starts from, and its better single's closed share.
PairSpec = tuple[list[PlantEffect], dict[str, float], float]


def fit_pairs(
    fits: Fits,
    singles: Sequence[Entry],
    by_id: dict[str, PlantEffect],
    effects: Sequence[PlantEffect],
    nominal_values: dict[str, float],
    screen_windows: Sequence[Window],
    record: Sequence[Window],
) -> list[Entry]:
    """The pairs worth fitting (``pair_specs``), fitted and judged; ``singles`` best first."""
    specs = pair_specs(fits, singles, by_id, effects, nominal_values, screen_windows, record)
    fitted = fits.stage("pairs", [(members, start) for members, start, _ in specs])
    for (members, _, best_single), pair in zip(specs, fitted, strict=True):
        judge_pair(fits, pair, members, best_single, singles[0])
    return fitted


def pair_specs(
    fits: Fits,
    singles: Sequence[Entry],
    by_id: dict[str, PlantEffect],
    effects: Sequence[PlantEffect],
    nominal_values: dict[str, float],
    screen_windows: Sequence[Window],
    record: Sequence[Window],
) -> list[PairSpec]:
    """The pairs worth fitting (module docstring); none where the best single leaves no gap."""
    options = fits.options
    specs: list[PairSpec] = []
    done = (
        bool(singles)
        and singles[0].qualifies
        and _leaves_no_gap(singles[0], fits.floors, options.no_gap_excess)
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
            fits.evaluator, screen_windows, fits.nominal_params, leader_values, rest, bar.advance, record
        )
    for c in worth_fitting(seconds)[: options.second_from]:
        if frozenset((leader.effects[0], c.effect_id)) in paired:
            continue
        second = restricted(originals[c.effect_id], c)
        specs.append(
            ([by_id[leader.effects[0]], second], {**leader_values, **c.start}, leader.closed_excess_pct)
        )
    return specs


def judge_pair(
    fits: Fits, pair: Entry, members: Sequence[PlantEffect], best_single: float, leader: Entry
) -> None:
    """A fitted pair's standing: it must beat its better single clearly (by the margin, or by half
    of what that single leaves when it leaves less than twice the margin) and need both members;
    and a pair with a transducer's gain and offset, which soak up what any model leaves on that
    signal, must beat the best single where the calibration acts."""
    options = fits.options
    fits.finish(pair, tuple(p for m in members for p in m.params))
    margin = min(options.pair_margin_pct, 0.5 * max(100.0 - best_single, 0.0))
    members_on = all(not _within(pair.params, m.params) for m in members)
    if pair.closed_excess_pct < best_single + margin or not members_on:
        pair.qualifies = pair.partly = False
        pair.notes.append("not clearly better than its better single effect")
    why = calibration_pair_earns(
        pair, leader, fits.floors, options.pair_margin_pct, options.min_closed_excess
    )
    if why:
        pair.qualifies = pair.partly = False
        pair.notes.append(why)


def _leaves_no_gap(entry: Entry, floors: dict[str, float], no_gap_excess: float) -> bool:
    """True when what an entry leaves on the held-out data would be called no gap (every signal's
    excess over its noise floor within ``no_gap_excess``): then there is no second effect to seek."""
    return all(excess(v, floors.get(s, 0.0)) <= no_gap_excess for s, v in entry.held_out.per_signal.items())


def _within(values: dict[str, float], params: Sequence[FitParam]) -> bool:
    """Whether every magnitude of an effect is within its tolerance of its null value: not on."""
    magnitudes = [p for p in params if p.magnitude]
    return all(abs(values.get(p.name, p.null) - p.null) <= p.tolerance for p in magnitudes)
