"""The law families of the blind benchmark (``hst_laws``, ``cylinder_laws``): each effect the truth
simulators hide, in further laws the library was not written in, their parameters drawn per case.
Each law is off at level 0 (the bare truth bit for bit), shows in the logs at a case's level on most
draws, and the case sets are well-formed and the same for the same seed."""

from __future__ import annotations

import re
from functools import cache
from typing import Any

import numpy as np
import pytest

from hil_plant.bench.gap_cases import (
    CYLINDER_FAMILIES,
    DETECTABLE,
    FAMILIES,
    FORMS,
    LAW_FAMILIES,
    LAW_LEVELS,
    LAWS,
    TRUTH_EFFECTS,
    Case,
    case_rig,
    family_cases,
    hidden_effect_size,
)
from hil_plant.bench.gap_cases_cylinder import CYLINDER_FORMS, CYLINDER_LAWS, CYLINDER_STRONG
from hil_plant.bench.gap_truth import (
    STARTS,
    SensorModel,
    TruthParams,
    _hysteresis_rate,
    _lapped_opening,
    _opening,
    _power_flow,
    law_generator,
    log_signals,
    readings_of,
    simulate_truth,
)
from hil_plant.bench.gap_truth_cylinder import TRANSDUCERS as CYLINDER_TRANSDUCERS
from hil_plant.bench.gap_truth_cylinder import (
    CylinderTruthParams,
    cylinder_readings,
    simulate_cylinder_truth,
)

NAME = re.compile(r"^(cyl_)?([a-z_]+)~([a-z_]+)@([0-9.]+)$")
SHORT_S = 0.3


def _hst_inputs() -> tuple[np.ndarray, np.ndarray]:
    """0.3 s: a current step up, one through zero, and a load step (10 kHz tables)."""
    t = np.arange(round(SHORT_S / 1e-4) + 2) * 1e-4
    current = np.where(t < 0.1, 4.0, np.where(t < 0.2, 9.0, -2.0))
    rpl = np.where(t < 0.15, 5e9, 3e10)
    return current, rpl


def _cylinder_inputs() -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(round(SHORT_S / 1e-4) + 2) * 1e-4
    command = np.where(t < 0.1, 4.0, np.where(t < 0.2, -5.0, 40.0))
    force = np.where(t < 0.15, 0.0, 100.0)
    return command, force


def _hst_log(params: TruthParams, sensors: SensorModel) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    current, rpl = _hst_inputs()
    states = simulate_truth(params, current, rpl, SHORT_S, seed=5, start="rest")
    return states, log_signals(readings_of(states, params), sensors, seed=5)


def _cylinder_log(
    params: CylinderTruthParams, sensors: SensorModel
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    command, force = _cylinder_inputs()
    states = simulate_cylinder_truth(params, command, force, SHORT_S, start="rest")
    logged = log_signals(cylinder_readings(states), sensors, seed=5, transducers=CYLINDER_TRANSDUCERS)
    return states, logged


@cache
def _bare(rig: str) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    if rig == "hst":
        return _hst_log(TruthParams(), SensorModel())
    return _cylinder_log(CylinderTruthParams(), SensorModel())


def _same(a: tuple[np.ndarray, dict[str, np.ndarray]], b: tuple[np.ndarray, dict[str, np.ndarray]]) -> bool:
    return bool(np.array_equal(a[0], b[0]) and a[1].keys() == b[1].keys()) and all(
        np.array_equal(a[1][k], b[1][k]) for k in a[1]
    )


@pytest.mark.parametrize("key", sorted(LAWS), ids="~".join)
def test_each_hst_law_at_zero_strength_is_the_bare_truth_bit_for_bit(key: tuple[str, str]) -> None:
    rig, sensors = LAWS[key](0.0, law_generator(3, 0), TruthParams(), SensorModel())
    assert _same(_hst_log(rig, sensors), _bare("hst"))
    # and at its strength it is not (the comparison can fail)
    rig, sensors = LAWS[key](1.0, law_generator(3, 0), TruthParams(), SensorModel())
    assert not _same(_hst_log(rig, sensors), _bare("hst"))


@pytest.mark.parametrize("key", sorted(CYLINDER_LAWS), ids="~".join)
def test_each_cylinder_law_at_zero_strength_is_the_bare_truth_bit_for_bit(key: tuple[str, str]) -> None:
    rig, sensors = CYLINDER_LAWS[key](0.0, law_generator(3, 0), CylinderTruthParams(), SensorModel())
    assert _same(_cylinder_log(rig, sensors), _bare("cylinder"))
    rig, sensors = CYLINDER_LAWS[key](1.0, law_generator(3, 0), CylinderTruthParams(), SensorModel())
    assert not _same(_cylinder_log(rig, sensors), _bare("cylinder"))


def _family_case(family: str, key: tuple[str, str], seed: int) -> Case:
    return next(
        c for c in family_cases(family, seed) if c.hidden and (c.hidden[0].effect_id, c.hidden[0].form) == key
    )


def _above_on_most_draws(family: str, key: tuple[str, str], held_s: float) -> None:
    """The law's case of seeds 0, 1 and 2 (each its own level, start and draws), on a shortened
    held-out run: above the detectability threshold on at least two."""
    sizes = [hidden_effect_size(_family_case(family, key, seed), held_s) for seed in (0, 1, 2)]
    assert sum(size >= DETECTABLE for size in sizes) >= 2, sizes


@pytest.mark.parametrize("key", sorted(LAWS), ids="~".join)
def test_each_hst_law_shows_above_the_threshold_on_most_draws(key: tuple[str, str]) -> None:
    _above_on_most_draws("hst_laws", key, 3.0)


@pytest.mark.parametrize("key", sorted(CYLINDER_LAWS), ids="~".join)
def test_each_cylinder_law_shows_above_the_threshold_on_most_draws(key: tuple[str, str]) -> None:
    _above_on_most_draws("cylinder_laws", key, 3.0)


@pytest.mark.parametrize(
    ("family", "laws", "effects", "forms"),
    [
        ("hst_laws", LAWS, TRUTH_EFFECTS, {f for _, f in FORMS}),
        ("cylinder_laws", CYLINDER_LAWS, tuple(CYLINDER_STRONG), {f for _, f in CYLINDER_FORMS}),
    ],
)
def test_the_law_families_are_well_formed(
    family: str, laws: dict[tuple[str, str], Any], effects: tuple[str, ...], forms: set[str]
) -> None:
    assert family in FAMILIES and family in LAW_FAMILIES
    assert (family in CYLINDER_FAMILIES) == family.startswith("cylinder")
    # every effect the truth hides, in at least two laws, none of them a form the truth had already
    for effect_id in effects:
        assert len([law for e, law in laws if e == effect_id]) >= 2, effect_id
    assert {e for e, _ in laws} == set(effects)
    assert not {law for _, law in laws} & (forms | {""})
    cases = family_cases(family)
    assert len({c.name for c in cases}) == len(cases)
    assert {(c.hidden[0].effect_id, c.hidden[0].form) for c in cases if c.hidden} == set(laws)
    clean = [c for c in cases if not c.hidden]
    assert len(clean) >= 4
    assert all(c.family == family for c in cases)
    for case in cases:
        if not case.hidden:
            continue
        (hidden,) = case.hidden
        match = NAME.match(case.name)
        assert match is not None, case.name
        assert (match.group(2), match.group(3)) == (hidden.effect_id, hidden.form)
        assert float(match.group(4)) == hidden.level
        assert LAW_LEVELS[0] <= hidden.level <= LAW_LEVELS[1]
    # the starts vary as the existing families' do
    assert len({c.start for c in cases}) >= 2
    if family == "hst_laws":
        assert {c.start for c in clean} == set(STARTS)


@pytest.mark.parametrize("family", LAW_FAMILIES)
def test_the_law_case_sets_are_the_same_for_a_seed_and_another_for_another(family: str) -> None:
    assert family_cases(family, 0) == family_cases(family, 0)
    assert family_cases(family, 1) != family_cases(family, 0)
    # the law's parameters are drawn per case: the same for the same case, another for another seed
    case = _family_case(family, ("leakage_change", "turbulent_port_a"), 0)
    other = _family_case(family, ("leakage_change", "turbulent_port_a"), 1)
    if family == "hst_laws":
        assert case_rig(case) == case_rig(case)
        assert case_rig(case)[0].port_a_leak_m3_s != case_rig(other)[0].port_a_leak_m3_s
    else:
        rng_a, rng_b = law_generator(case.seed, 0), law_generator(case.seed, 0)
        law = CYLINDER_LAWS["leakage_change", "turbulent_port_a"]
        p = CylinderTruthParams()
        assert law(1.0, rng_a, p, SensorModel()) == law(1.0, rng_b, p, SensorModel())
        assert law(1.0, law_generator(other.seed, 0), p, SensorModel()) != law(
            1.0, law_generator(case.seed, 0), p, SensorModel()
        )


def test_the_existing_families_are_untouched_by_the_laws() -> None:
    # the laws add families; the others keep their cases (and so their seeds)
    for family in FAMILIES:
        if family in LAW_FAMILIES:
            continue
        assert all(
            not c.hidden or (c.hidden[0].effect_id, c.hidden[0].form) not in LAWS
            for c in family_cases(family)
        )


def test_the_asymmetric_lap_shuts_each_side_at_its_own_overlap() -> None:
    assert _lapped_opening(2.0, 1.0, 0.5, 0.05, 0.0) == _opening(2.0, 1.0, 0.05)
    assert _lapped_opening(-2.0, 1.0, 0.5, 0.05, 0.0) == _opening(-2.0, 0.5, 0.05)
    assert (
        _lapped_opening(-0.4, 1.0, 0.5, 0.05, 0.0) == 0.0 and _lapped_opening(0.9, 1.0, 0.5, 0.05, 0.0) == 0.0
    )


def test_the_soft_lap_opens_quadratically_then_lags_by_half_its_width() -> None:
    soft = 3.0
    assert _lapped_opening(1.0, 0.0, -1.0, 0.05, soft) == pytest.approx(1.0 / (2.0 * soft))
    assert _lapped_opening(-5.0, 0.0, -1.0, 0.05, soft) == pytest.approx(-(5.0 - 0.5 * soft))


def test_the_power_flow_matches_at_its_match_and_follows_its_exponent() -> None:
    match, laminar = 20.0e5, 1.0e5
    for exponent in (0.5, 0.7, 1.0):
        assert _power_flow(match, 2e-11, match, exponent, laminar) == pytest.approx(2e-11 * match)
        ratio = _power_flow(8.0 * match, 1.0, match, exponent, laminar) / _power_flow(
            match, 1.0, match, exponent, laminar
        )
        assert ratio == pytest.approx(8.0**exponent, rel=0.01)
    assert _power_flow(-match, 1.0, match, 0.6, laminar) == -_power_flow(match, 1.0, match, 0.6, laminar)


def test_the_hysteresis_holds_inside_its_band_and_lags_outside() -> None:
    assert _hysteresis_rate(1.2, 1.0, 0.3, 2e-3) == 0.0
    assert _hysteresis_rate(1.5, 1.0, 0.3, 2e-3) == pytest.approx(0.2 / 2e-3)
    assert _hysteresis_rate(0.5, 1.0, 0.3, 2e-3) == pytest.approx(-0.2 / 2e-3)


def test_a_law_case_says_its_law_so_the_scoring_names_the_library_effect() -> None:
    case = family_cases("hst_laws")[-1]
    (hidden,) = case.hidden
    assert hidden.form in {law for _, law in LAWS} and hidden.effect_id in TRUTH_EFFECTS
    assert case.name.startswith(f"{hidden.effect_id}~{hidden.form}@")
