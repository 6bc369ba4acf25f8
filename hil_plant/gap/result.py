"""What a gap diagnosis found (``Diagnosis``): everything the report and diagnosis.json show.

Its fields are declared in the order diagnosis.json writes them, each with how it is written
(``serialise``): ``Diagnosis.to_json`` is the generic writer on it, nothing written by hand.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from hil_plant.gap.baseline import Move
from hil_plant.gap.localise import SignalLocation
from hil_plant.gap.rank import Entry, HeldOut, Likely
from hil_plant.gap.screen import Candidate
from hil_plant.gap.serialise import derived, json_field, to_json

_OMIT = json_field(omit=True)


def _by_regime(d: Diagnosis) -> dict[str, Any]:
    return {loc.signal: {r.regime: r for r in loc.regimes} for loc in d.locations}


def _by_regime_exclusive(d: Diagnosis) -> dict[str, Any]:
    return {loc.signal: {r.regime: r for r in loc.partition} for loc in d.locations}


def _spectrum(d: Diagnosis) -> dict[str, Any]:
    return {loc.signal: loc.spectrum for loc in d.locations if loc.spectrum is not None}


@dataclass(kw_only=True)
class Diagnosis:
    """Everything the report and diagnosis.json show; the fields in the order the JSON has them."""

    plant: str
    config: str
    runs: list[str]
    signals: list[str]
    withheld: list[str] = field(default_factory=list, metadata=json_field(key="withheld_signals"))
    held_out: str  # where the held-out data is, in words
    gap_before: dict[str, float]  # the config model's held-out gap
    gap_before_all: dict[str, float] = field(metadata=json_field(key="gap_before_all_data"))
    nominal_refit: dict[str, float]  # the baseline's values of the re-fitted parameters
    nominal_config: dict[str, float] = field(default_factory=dict)  # their config values
    gap_nominal_refit: dict[str, float]  # the baseline's held-out gap
    # the re-fit as fitted, each parameter's move with the baseline's decision, and the held-out
    # NRMSE per signal at the config's values, the re-fit's and the baseline's (``baseline``)
    refit_kept: str = field(default="all", metadata=json_field(group="refit", key="kept"))
    refit_fitted: dict[str, float] = field(
        default_factory=dict, metadata=json_field(group="refit", key="fitted")
    )
    refit_moves: list[Move] = field(default_factory=list, metadata=json_field(group="refit", key="params"))
    refit_held_out: dict[str, dict[str, float]] = field(
        default_factory=dict, metadata=json_field(group="refit", key="held_out")
    )
    floors: dict[str, float] = field(metadata=json_field(key="noise_floor"))
    # the config model's and the baseline's gap on the fit windows: the data the re-fit was fitted
    # on (the held-out figures are where it is judged)
    fit_windows_s: float = field(default=0.0, metadata=json_field(group="fit_windows", key="seconds"))
    gap_fit_before: dict[str, float] = field(
        default_factory=dict, metadata=json_field(group="fit_windows", key="gap_before")
    )
    gap_fit_refit: dict[str, float] = field(
        default_factory=dict, metadata=json_field(group="fit_windows", key="gap_nominal_refit")
    )
    # readings of the model left out of the comparison, and why (not in a file, withheld, integrating)
    not_compared: dict[str, str] = field(default_factory=dict)
    # by regime: share of each signal's gap, first and last sample (``localise.where_it_lives``)
    where: list[dict[str, Any]] = field(metadata=json_field(exact_keys=("run",)))
    # contiguous stretches of a regime with the largest shares
    stretches: list[dict[str, Any]] = field(metadata=json_field(exact_keys=("run",)))
    _by_regime: None = field(
        default=None, init=False, repr=False, metadata=derived(_by_regime, key="by_regime")
    )
    # the same over the exclusive partition of the regimes: time shares add up to 1
    _by_regime_exclusive: None = field(
        default=None,
        init=False,
        repr=False,
        metadata=derived(_by_regime_exclusive, key="by_regime_exclusive"),
    )
    regime_time: dict[str, float]
    regime_time_exclusive: dict[str, float] = field(default_factory=dict)
    _spectrum: None = field(default=None, init=False, repr=False, metadata=derived(_spectrum, key="spectrum"))
    screen: list[Candidate]
    ranking: list[Entry]
    verdict: str
    # where nothing explains the gap, the effect most likely behind it, in a form the library does
    # not have: what it closes and what it leaves where (``rank.most_likely``); else None
    likely: Likely | None = None
    # the model-form floor: per signal and regime of the exclusive partition, the held-out excess
    # left above ``no_gap_excess`` by the explanation (or the baseline when there is none), and
    # whether the explanation acts there (``conclusion.model_floor``)
    model_floor: list[dict[str, Any]] = field(
        default_factory=list, metadata=json_field(key="model_form_floor")
    )
    indistinguishable: list[list[str]]
    not_applicable: dict[str, str]
    timings: dict[str, float] = field(metadata=json_field(key="timings_s", digits=3))  # wall time
    frames_simulated: int = field(default=0, metadata=json_field(digits=None))
    notes: list[str] = field(default_factory=list)
    # for the report only
    locations: list[SignalLocation] = field(metadata=_OMIT)
    nominal_held_out: HeldOut = field(metadata=_OMIT)
    traces: dict[str, Any] = field(metadata=_OMIT)

    def to_json(self) -> dict[str, Any]:
        """diagnosis.json's content (``serialise.to_json``)."""
        written: dict[str, Any] = to_json(self)
        return written
