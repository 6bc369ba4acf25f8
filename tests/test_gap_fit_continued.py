"""The leading single fits continued where their evaluation budget stopped them (``_Fits._continued``),
and a fit that says whether its budget or a tolerance stopped it."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pytest

import hil_plant.gap.fits as diagnosis_module
from hil_plant.gap.effects import FitParam, PlantEffect
from hil_plant.gap.fit import fit
from hil_plant.gap.rank import Entry, HeldOut


class _Valley:
    """A stand-in evaluator whose residual is Rosenbrock's valley in two parameters: a trust region
    walks it in many short steps, so a small budget stops the fit well before the bottom at (1, 1)."""

    signals = ("speed_rad_s",)

    def window_weights(self, windows: Sequence[Any]) -> list[float]:
        return [1.0]

    def residual_vector(
        self, windows: Sequence[Any], values: Mapping[str, float], weights: Any
    ) -> np.ndarray:
        a, b = values["a"], values["b"]
        return np.array([10.0 * (b - a * a), 1.0 - a])


VALLEY = (FitParam("a", "1", -1.2, -5.0, 5.0), FitParam("b", "1", 1.0, -5.0, 5.0))


def test_a_fit_says_when_its_budget_stopped_it_and_goes_on_from_there() -> None:
    evaluator: Any = _Valley()
    short = fit(evaluator, [], VALLEY, max_nfev=3)
    assert short.budget_spent and not short.success
    assert short.cost < short.start_cost
    # continued from where it stopped, it goes on descending
    again = fit(evaluator, [], VALLEY, start=short.values, max_nfev=3)
    assert again.start_cost == pytest.approx(short.cost)
    assert again.cost < short.cost
    whole = fit(evaluator, [], VALLEY, max_nfev=500)
    assert not whole.budget_spent and whole.success
    assert whole.values["a"] == pytest.approx(1.0, abs=0.02)


def _held(gap: float) -> HeldOut:
    return HeldOut({"speed_rad_s": gap}, {}, gap, gap, np.zeros(1))


def _entry(effect_id: str, gap: float, spent: bool, magnitude: float = 1.0) -> Entry:
    return Entry(
        (effect_id,), {f"gap_{effect_id}": magnitude}, {}, {"J_kgm2": 0.015}, _held(gap), 2.0, 4.0,
        fit_budget_spent=spent,
    )  # fmt: skip


def _fits() -> Any:
    evaluator: Any = None
    return diagnosis_module.Fits(
        evaluator, [], (), [], {}, [], diagnosis_module.Options(quiet=True), _held(0.1)
    )


def _effect(effect_id: str) -> PlantEffect:
    return PlantEffect(effect_id, (FitParam(f"gap_{effect_id}", "1", 0.0, 0.0, 10.0),))


def test_the_two_leading_effects_stopped_by_their_budget_are_fitted_on_and_kept_where_held_out_data_improves(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    ids = ("bulk_modulus", "bulk_modulus", "valve_dynamics", "leakage_change", "valve_dead_band")
    jobs: list[tuple[list[PlantEffect], dict[str, float]]] = [([_effect(i)], {}) for i in ids]
    fitted = [
        _entry("bulk_modulus", 0.05, True, 0.7),  # the leader, stopped by its budget
        _entry("bulk_modulus", 0.06, True),  # the same effect's other variant: not a second leader
        _entry("valve_dynamics", 0.07, True),  # the second leader
        _entry("leakage_change", 0.08, True),  # third: left as it is
        _entry("valve_dead_band", 0.09, False),
    ]
    stages: list[list[Any]] = []
    # the leader's continued fits do better on held-out data twice; valve_dynamics's does worse
    answers = iter(
        [
            [_entry("bulk_modulus", 0.03, True, 2.1), _entry("valve_dynamics", 0.075, False)],
            [_entry("bulk_modulus", 0.02, True, 2.3)],
        ]
    )

    def stage(name: str, jobs: list[Any]) -> list[Entry]:
        assert name == "fit (continued)"
        stages.append(list(jobs))
        return next(answers)

    fits = _fits()
    monkeypatch.setattr(fits, "stage", stage)
    chosen = fits._continued(jobs, fitted)
    # first round: the two leaders, each from where its fit stopped (its nominal values and its own)
    assert [[(j[0][0].effect_id, j[1]) for j in s] for s in stages] == [
        [
            ("bulk_modulus", {"J_kgm2": 0.015, "gap_bulk_modulus": 0.7}),
            ("valve_dynamics", {"J_kgm2": 0.015, "gap_valve_dynamics": 1.0}),
        ],
        # second round: valve_dynamics did worse and is not tried again; the third effect does not
        # step up
        [("bulk_modulus", {"J_kgm2": 0.015, "gap_bulk_modulus": 2.1})],
    ]
    assert len(stages) == diagnosis_module.CONTINUE_ROUNDS
    assert chosen[0].params == {"gap_bulk_modulus": 2.3}
    assert chosen[0].held_out.gap == 0.02
    # the cost it started from stays the first fit's
    assert chosen[0].fit_start_cost == fitted[0].fit_start_cost
    assert chosen[1:] == fitted[1:]


def test_leaders_whose_fits_converged_are_not_fitted_again(monkeypatch: pytest.MonkeyPatch) -> None:
    jobs: list[tuple[list[PlantEffect], dict[str, float]]] = [
        ([_effect(i)], {}) for i in ("bulk_modulus", "valve_dynamics", "leakage_change")
    ]
    fitted = [
        _entry("bulk_modulus", 0.05, False),
        _entry("valve_dynamics", 0.07, False),
        _entry("leakage_change", 0.08, True),
    ]
    fits = _fits()
    monkeypatch.setattr(fits, "stage", lambda name, jobs: pytest.fail("fitted again without cause"))
    assert fits._continued(jobs, fitted) == fitted
    # one leader stopped by its budget: it alone goes on, and keeps its fit where it did no better
    fitted[1] = dataclasses.replace(fitted[1], fit_budget_spent=True)
    calls: list[int] = []

    def stage(name: str, jobs: list[Any]) -> list[Entry]:
        calls.append(len(jobs))
        return [_entry("valve_dynamics", 0.09, False)]

    monkeypatch.setattr(fits, "stage", stage)
    assert fits._continued(jobs, fitted) == fitted
    assert calls == [1]
