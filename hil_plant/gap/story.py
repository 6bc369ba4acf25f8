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
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from hil_plant.gap.effects import FitParam, describe
from hil_plant.gap.options import Options
from hil_plant.gap.rank import Entry
from hil_plant.gap.result import Diagnosis

__all__ = ["TOLERANCE", "Size", "Story", "best_entry", "story_lines", "tell"]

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
        """False where the interval is not finite, where a magnitude's reaches the effect's null
        (the data would take the effect away as readily), or where a shape's spans the whole range
        the fit searched (the data say nothing of it)."""
        if not (math.isfinite(self.low) and math.isfinite(self.high)):
            return False
        if self.magnitude:
            return not self.low <= self.null <= self.high
        low, high = self.search
        return not (self.low <= low * (1 + 1e-6) + 1e-300 and self.high >= high * (1 - 1e-6))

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
        return lines
    role = "the explanation" if story.qualifies else "the best candidate, not an explanation"
    lines.append(f"{role}: {story.effect} ({story.description})")
    lines += [f"size: {size.text()}" for size in story.sizes]
    if story.verdict == "partly_explained" and story.closed_where_acts_pct is not None:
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
    return lines
