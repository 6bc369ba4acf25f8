"""The diagnosis's one story, told once: what the terminal prints and what the report opens with, in
the same numbers.

The story is the verdict, the explanation (``report.best_entry``: the first entry that qualifies,
else partly qualifies, else the best-ranked candidate), its size in physical units with its 95 %
interval, what it closes, what it leaves and where, and where it makes a signal worse. Every figure
is read off one entry and one partition of the held-out data into regimes (``HeldOut.cell_excess``:
the excess over the noise floor per signal and regime, NRMSE on the signal's whole span), so no two
sentences can disagree:

- a parameter is *not identified* when its interval reaches the value at which the effect is absent
  (its null): the data would take the effect away as readily as keep it;
- the explanation *leaves* the cells (signal, regime) of the model-form floor
  (``Diagnosis.model_floor``: its excess stays above the model-form tolerance), and *makes one
  worse* where its excess there grows by more than that tolerance over the baseline's (the nominal
  re-fit's).

Where nothing explains the gap, the story tells one of four things (``hil_plant.gap.rank``): the
most likely effect, in a form the library does not have, with what its own entry closes and leaves
where (``Diagnosis.likely``); no one effect standing out, where the first closes much of the gap
but not clearly more than another; the re-fit of the nominal parameters, where the first entry has
no size beyond its null (what it closes is the re-fit's: the effect adds nothing); or that nothing
the library knows fits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from hil_plant.gap.effects import FitParam, describe
from hil_plant.gap.metrics import combined_gap, excess
from hil_plant.gap.options import Options
from hil_plant.gap.rank import (
    LIKELY_LEAD_PCT,
    Entry,
    Likely,
    closes_much,
    holds_null,
    informative,
    strongest_rival,
)
from hil_plant.gap.result import Diagnosis

__all__ = ["TOLERANCE", "Size", "Story", "best_entry", "likely_line", "story_lines", "tell"]

#: the model-form tolerance of the verdict, NRMSE above the noise floor (``Options.no_gap_excess``)
TOLERANCE = Options().no_gap_excess


def best_entry(diagnosis: Diagnosis) -> Entry | None:
    """The explanation (the best entry that qualifies, else partly qualifies), else the best-ranked
    candidate, else None."""
    return next(
        (e for e in diagnosis.ranking if e.qualifies),
        next((e for e in diagnosis.ranking if e.partly), diagnosis.ranking[0] if diagnosis.ranking else None),
    )


@dataclass(frozen=True)
class Size:
    """One fitted parameter of the explanation: its value, interval, and whether the data pin it."""

    name: str
    value: float
    low: float
    high: float
    null: float
    unit: str
    magnitude: bool = True  # how strong the effect is (else a shape: a Stribeck speed)
    search: tuple[float, float] = (-math.inf, math.inf)  # the range the fit searched

    @property
    def identified(self) -> bool:
        """False where the interval is not finite or spans the whole range the fit searched (the
        data say nothing of it: ``rank.informative``), or where a magnitude's holds the effect's
        null (the data would take the effect away as readily: ``rank.holds_null``)."""
        if not informative(self.low, self.high, self.search):
            return False
        return not (self.magnitude and holds_null(self.low, self.high, self.null, self.search))

    def text(self) -> str:
        unit = f" {self.unit}" if self.unit and self.unit != "1" else ""
        if not self.identified:
            return f"{self.name} = {self.value:.4g}{unit}, not identified (95 % interval {self._interval()})"
        return f"{self.name} = {self.value:.4g}{unit} (95 % interval {self._interval()}{unit})"

    def _interval(self) -> str:
        return f"[{self.low:.4g}, {self.high:.4g}]"


@dataclass(frozen=True)
class Story:
    verdict: str
    effect: str | None
    description: str
    sizes: tuple[Size, ...]
    closed_excess_pct: float | None  # of the held-out gap above the noise floor
    shrink_pct: float | None  # of the whole held-out gap, combined NRMSE
    qualifies: bool
    closed_where_acts_pct: float | None = None  # of the excess in the cells where it acts
    left: tuple[tuple[str, str, float, float, bool], ...] = ()  # signal, regime, before, after, acts
    worse: tuple[tuple[str, str, float, float], ...] = field(default=())  # signal, regime, before, after
    sized: bool = True  # a magnitude held away from its null (``Entry.sized``)
    likely: Likely | None = None  # the most likely effect (``Diagnosis.likely``)
    # where the first closes much but not clearly more than another: that one, what it closes, and
    # whether it has a size (else what it closes is the nominal parameters re-fitted beside it)
    rival: tuple[str, float, bool] | None = None
    # where the entry has no size: what the nominal re-fit (the baseline's, and the entry's nominal
    # parameters fitted beside it) closes of the config model's held-out gap above the noise floor
    refit_closes_pct: float | None = None


def _sizes(diagnosis: Diagnosis, entry: Entry) -> tuple[Size, ...]:
    declared = {p.name: p for effect in entry.effects for p in _declared(diagnosis.plant, effect)}
    found = []
    for name, value in entry.params.items():
        low, high = entry.ci.get(name, (math.nan, math.nan))
        param = declared.get(name)
        if param is None:  # a nominal parameter fitted beside the effect's, or a hand-built entry
            found.append(Size(name, value, low, high, 0.0, "", magnitude=False))
            continue
        search = (param.low, param.high)
        found.append(Size(name, value, low, high, param.null, param.unit, param.magnitude, search))
    return tuple(found)


def _declared(plant: str, effect_id: str) -> tuple[FitParam, ...]:
    """The fit parameters the plant declares for ``effect_id`` (nulls and units); none when the
    plant is not a registered rig (a diagnosis built by hand)."""
    from hil_plant.errors import ConfigError
    from hil_plant.gap.plants import gap_plant

    try:
        effect = gap_plant(plant).effects.get(effect_id)
    except (KeyError, ConfigError):
        return ()
    return effect.params if effect is not None else ()


def tell(diagnosis: Diagnosis, tolerance: float = TOLERANCE) -> Story:
    """The story of ``diagnosis`` (module docstring); ``tolerance`` is the model-form tolerance of
    the verdict (``Options.no_gap_excess``), NRMSE above the noise floor."""
    entry = best_entry(diagnosis) if diagnosis.verdict != "no_gap" else None
    if entry is None:
        return Story(diagnosis.verdict, None, "", (), None, None, False)
    # what it leaves is the model-form floor the report tabulates: the same cells, the same numbers
    left, worse = [], []
    for cell in diagnosis.model_floor:
        signal, regime = cell["signal"], cell["regime"]
        before, after = float(cell["excess_baseline"]), float(cell["excess_left"])
        left.append((signal, regime, before, after, bool(cell["explanation_acts"])))
        if math.isfinite(before) and after > before + tolerance:
            worse.append((signal, regime, before, after))
    left.sort(key=lambda c: -c[3])
    worse.sort(key=lambda c: -(c[3] - c[2]))
    return Story(
        diagnosis.verdict,
        entry.name,
        "; ".join(describe(x) for x in entry.effects),
        _sizes(diagnosis, entry),
        entry.closed_excess_pct,
        entry.shrink_pct,
        entry.qualifies or entry.partly,
        entry.closed_where_acts_pct,
        tuple(left),
        tuple(worse),
        # an explanation stands on the held-out data, its interval's reach aside (``rank``)
        sized=entry.sized or entry.qualifies or entry.partly,
        likely=diagnosis.likely,
        rival=_rival(diagnosis, entry),
        refit_closes_pct=None if entry.sized else _refit_closes_pct(diagnosis, entry),
    )


def _rival(diagnosis: Diagnosis, entry: Entry) -> tuple[str, float, bool] | None:
    """Where the first entry closes much of the gap but is not the most likely effect for want of a
    lead (``rank.most_likely``), the other effect that closes most, and what it closes."""
    if diagnosis.verdict != "unexplained" or diagnosis.likely is not None or not diagnosis.ranking:
        return None
    if entry is not diagnosis.ranking[0] or not closes_much(entry):
        return None
    rival = strongest_rival(diagnosis.ranking)
    if rival is None:
        return None
    tied = any(entry.name in pair and rival.name in pair for pair in diagnosis.indistinguishable)
    if entry.closed_excess_pct - rival.closed_excess_pct >= LIKELY_LEAD_PCT and not tied:
        return None  # it was too small in absolute terms instead: nothing fits
    return rival.name, rival.closed_excess_pct, rival.sized


def _refit_closes_pct(diagnosis: Diagnosis, entry: Entry) -> float | None:
    """What the nominal parameters re-fitted (the baseline's, then the entry's beside its effect at
    its null) close of the config model's held-out gap above the noise floor, percent."""
    floors = diagnosis.floors
    config = combined_gap({s: excess(v, floors.get(s, 0.0)) for s, v in diagnosis.gap_before.items()})
    if not config > 0.0:
        return None
    return 100.0 * (config - entry.held_out.excess) / config


NOTHING_FITS = (
    "nothing the library knows fits: no effect of the library, alone or in pairs, with a size beyond its "
    "null closes a meaningful share of the held-out gap: the cause is probably outside the library"
)

_VERDICTS = {
    "explained": "explained",
    "partly_explained": "partly explained",
    "unexplained": "unexplained",
    "no_gap": "no gap",
}


def story_lines(story: Story, most: int = 3) -> list[str]:
    """The story in sentences (plain text; the report adds its emphasis): the verdict and the
    explanation, its size, what it closes, what it leaves where, and where it makes things worse."""
    lines = [f"verdict: {_VERDICTS.get(story.verdict, story.verdict)}"]
    if story.effect is None:
        return lines + ([NOTHING_FITS] if story.verdict == "unexplained" else [])
    if story.likely is not None:
        lines.append(likely_line(story.likely, most))
    role = "the explanation" if story.qualifies else "the best candidate, not an explanation"
    lines.append(f"{role}: {story.effect} ({story.description})")
    lines += [f"size: {size.text()}" for size in story.sizes]
    if not story.sized:
        refit = story.refit_closes_pct
        closes = f"closes {refit:.1f} %" if refit is not None and refit > 0.0 else "closes none"
        lines.append(
            f"the re-fit of the nominal parameters {closes} of the config model's held-out gap above the "
            f"noise floor; {story.effect} adds nothing: no size of it stands beyond its null (its fitted "
            f"value is the null, or its 95 % interval holds it), so the {story.closed_excess_pct:.1f} % its "
            "fit closes beyond the baseline is its nominal parameters' re-fit"
        )
    elif story.likely is not None:
        pass  # what it closes and leaves is the likely line's
    elif story.verdict == "partly_explained" and story.closed_where_acts_pct is not None:
        elsewhere = [f"{c[0]} in {c[1]}" for c in story.left if not c[4]][:most]
        lines.append(
            f"closes {story.closed_where_acts_pct:.1f} % of the held-out gap above the noise floor where "
            f"it acts ({story.closed_excess_pct:.1f} % of all of it); a remainder lives elsewhere, where no "
            f"library effect explains it: {', '.join(elsewhere) or '-'}"
        )
    else:
        lines.append(
            f"closes {story.closed_excess_pct:.1f} % of the held-out gap above the noise floor "
            f"({story.shrink_pct:.1f} % of the whole held-out gap, combined NRMSE)"
        )
    worse = {(signal, regime) for signal, regime, _, _ in story.worse}
    for signal, regime, before, after, acts in story.left[:most]:
        where = (
            "where it makes it worse"
            if (signal, regime) in worse
            else "where it acts"
            if acts
            else "where it does not act"
        )
        if not story.qualifies:
            # with no explanation the model-form floor is the baseline's own: nothing was left by it
            lines.append(
                f"remains: {signal} in {regime}: {100 * after:.2f} % NRMSE above the noise floor after "
                "the nominal re-fit"
            )
            continue
        lines.append(
            f"leaves: {signal} in {regime}: {100 * after:.2f} % NRMSE above the noise floor, {where} "
            f"(baseline {100 * before:.2f} % NRMSE)"
        )
    for signal, regime, before, after in story.worse[:most]:
        lines.append(
            f"makes worse: {signal} in {regime}: {100 * before:.2f} % -> {100 * after:.2f} % NRMSE above the "
            "noise floor"
        )
    if story.verdict == "unexplained" and story.likely is None:
        if story.rival is not None:
            name, closed, sized = story.rival
            other = name if sized else f"the nominal parameters re-fitted beside {name} (at its null)"
            lines.append(
                f"no one effect of the library stands out: {story.effect} closes "
                f"{story.closed_excess_pct:.1f} % of the held-out gap above the noise floor, and {other} "
                f"{closed:.1f} %: less than {LIKELY_LEAD_PCT:.0f} points apart, or not told apart by the data"
            )
        else:
            lines.append(NOTHING_FITS)
    return lines


def likely_line(likely: Likely, most: int = 3) -> str:
    """``most likely <effect>, in a form the library does not have: it closes N %, and leaves M % in
    <cells>``, the figures its own entry's (``rank.most_likely``)."""
    cells = ", ".join(
        f"{c.signal} in {c.regime} ({100 * c.excess:.2f} % NRMSE above the noise floor)"
        for c in likely.leaves[:most]
    )
    where = f"in {cells}" if cells else "below the model-form tolerance in every signal and regime"
    return (
        f"most likely {likely.effect}, in a form the library does not have: it closes "
        f"{likely.closes_pct:.1f} % of the held-out gap above the noise floor, and leaves "
        f"{likely.leaves_pct:.1f} % {where}"
    )
