"""The rules that decide what the diagnosis says, on held-out figures built by hand (no fit runs):
the nominal re-fit kept only where it earns its place, a calibration pair kept only where it beats
the best single effect on the signals it touches, and an effect that closes its part while a
remainder lives in another regime called ``partly_explained``, with the remainder named."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import numpy as np
import pytest

from hil_plant.gap.baseline import judge_refit
from hil_plant.gap.effects import FitParam
from hil_plant.gap.metrics import (
    LEVEL_SHARE,
    combined_gap,
    excess,
    has_level,
    noise_floor,
    nrmse,
    signal_range,
)
from hil_plant.gap.rank import (
    LIKELY_LEAD_PCT,
    LIKELY_SHARE,
    Entry,
    HeldOut,
    calibration_pair_earns,
    finish,
    has_size,
    holds_null,
    indistinguishable,
    most_likely,
    ranking_order,
    verdict,
)

FLOORS = {"speed_rad_s": 0.001, "p_pump_bar": 0.001}


def _held(per_signal: Mapping[str, float], floors: Mapping[str, float] = FLOORS) -> HeldOut:
    exc = combined_gap({s: excess(v, floors.get(s, 0.0)) for s, v in per_signal.items()})
    return HeldOut(dict(per_signal), {}, combined_gap(per_signal), exc, np.zeros(2))


def _entry(effects: tuple[str, ...], held: HeldOut, params: dict[str, float] | None = None) -> Entry:
    return Entry(effects, params or {"gap_x": 1.0}, {}, {}, held, 1.0, 2.0)


# the re-fit ---------------------------------------------------------------------------------------


def _score(values: Mapping[str, float]) -> HeldOut:
    """a lowers the speed gap; b grows the pump pressure's; c and d grow it only together."""
    a, b, c, d = (values.get(k, 1.0) for k in "abcd")
    speed = 0.010 - 0.005 * (a - 1.0) / 0.1 - 0.001 * (c - 1.0) - 0.001 * (d - 1.0)
    pump = 0.005 + 0.01 * (b - 1.0) + 0.02 * (c - 1.0) * (d - 1.0)
    return _held({"speed_rad_s": speed, "p_pump_bar": pump})


def test_a_refit_that_grows_no_signal_beyond_the_noise_is_kept_whole() -> None:
    baseline = judge_refit(_score, {"a": 1.0, "b": 1.0}, {"a": 1.1, "b": 1.05}, FLOORS)
    # b grows the pump pressure's gap by 0.05 %: within its noise floor of 0.1 %
    assert baseline.kept == "all" and baseline.values == {"a": 1.1, "b": 1.05}
    assert all(m.kept for m in baseline.moves)
    assert baseline.held.per_signal == baseline.refit.per_signal


def test_a_refit_that_makes_a_signal_worse_keeps_only_the_parameters_that_do_not() -> None:
    baseline = judge_refit(_score, {"a": 1.0, "b": 1.0}, {"a": 1.1, "b": 1.5}, FLOORS)
    assert baseline.kept == "some"
    assert baseline.values == {"a": 1.1, "b": 1.0}  # b's move is refused: the config's value stands
    moves = {m.name: m for m in baseline.moves}
    assert moves["a"].kept and not moves["b"].kept
    assert math.isclose(moves["b"].moved_pct, 50.0)
    assert "p_pump_bar 0.50 -> 1.00 %" in moves["b"].why
    assert baseline.refit.per_signal["p_pump_bar"] > baseline.config.per_signal["p_pump_bar"] + 0.001
    assert baseline.held.per_signal["p_pump_bar"] == baseline.config.per_signal["p_pump_bar"]
    assert baseline.held.per_signal["speed_rad_s"] < baseline.config.per_signal["speed_rad_s"]


def test_parameters_that_pass_alone_but_not_together_leave_the_config_standing() -> None:
    config = {"c": 1.0, "d": 1.0}
    baseline = judge_refit(_score, config, {"c": 2.0, "d": 2.0}, FLOORS)
    assert baseline.kept == "none" and baseline.values == config
    assert not any(m.kept for m in baseline.moves)
    assert all("together" in m.why for m in baseline.moves)


# calibration pairs -------------------------------------------------------------------------------


def test_a_calibration_pair_must_beat_the_best_single_on_the_signals_it_calibrates() -> None:
    single = _entry(("valve_dead_band",), _held({"speed_rad_s": 0.004, "p_pump_bar": 0.020}))
    params = {"gap_dead_band_mA": 1.0, "gain:p_pump_bar": 1.02, "bias:p_pump_bar": 0.0}
    # a little better on the calibrated signal (0.020 -> 0.019): not a clear margin
    close = _entry(
        ("valve_dead_band", "sensor_bias_gain"), _held({"speed_rad_s": 0.004, "p_pump_bar": 0.019}), params
    )
    why = calibration_pair_earns(close, single, FLOORS, 10.0, 0.0025)
    assert "valve_dead_band stands" in why and "p_pump_bar" in why
    clear = _entry(close.effects, _held({"speed_rad_s": 0.004, "p_pump_bar": 0.008}), params)
    assert calibration_pair_earns(clear, single, FLOORS, 10.0, 0.0025) == ""
    # a pair without the calibration is not this rule's to judge
    other = _entry(("valve_dead_band", "bulk_modulus"), close.held_out)
    assert calibration_pair_earns(other, single, FLOORS, 10.0, 0.0025) == ""


# partly explained --------------------------------------------------------------------------------

TIME = {"dynamic": 0.5, "reversal": 0.1, "steady": 0.4}
MAGNITUDE = (FitParam("gap_x", "1", 0.0, 0.0, 10.0, tolerance=0.1),)


def _cells(cells: dict[str, float]) -> HeldOut:
    """One signal (speed, no noise floor) with these excesses by regime."""
    per_signal = {"speed_rad_s": math.sqrt(sum(TIME[r] * e * e for r, e in cells.items()))}
    held = _held(per_signal, {})
    held.cell_excess = {"speed_rad_s": dict(cells)}
    held.time_share = dict(TIME)
    return held


NOMINAL = _cells({"dynamic": 0.02, "reversal": 0.03, "steady": 0.001})


def _finished(
    cells: dict[str, float],
    value: float = 1.0,
    ci: tuple[float, float] = (math.nan, math.nan),
    effects: tuple[str, ...] = ("valve_dead_band",),
) -> Entry:
    entry = _entry(effects, _cells(cells), {"gap_x": value})
    entry.ci = {"gap_x": ci}
    finish(entry, NOMINAL, 0.5, MAGNITUDE, 0.0025, 0.006)
    return entry


def test_an_effect_that_closes_its_regime_with_a_remainder_elsewhere_is_partly_explained() -> None:
    entry = _finished({"dynamic": 0.002, "reversal": 0.03, "steady": 0.001})
    # overall it closes less than half of the excess: not "explained"
    assert not entry.qualifies and entry.closed_excess_pct < 50.0
    assert entry.partly and entry.acts_in == [("speed_rad_s", "dynamic")]
    assert entry.closed_where_acts_pct > 95.0
    assert entry.remainder_cells == [("speed_rad_s", "reversal")]
    assert verdict([entry], NOMINAL, {}, 0.006) == "partly_explained"


def test_no_partial_explanation_where_the_effect_leaves_its_own_regime_half_open() -> None:
    weak = _finished({"dynamic": 0.016, "reversal": 0.03, "steady": 0.001})  # 36 % of its energy
    assert ("speed_rad_s", "dynamic") in weak.acts_in and not weak.partly
    within = _finished({"dynamic": 0.002, "reversal": 0.03, "steady": 0.001}, value=0.05)
    assert not within.partly  # a magnitude within the ordinary spread is not a missing effect
    # closing one regime by spoiling another (a calibration fitted to one regime) is no part closed
    spoils = _finished({"dynamic": 0.002, "reversal": 0.06, "steady": 0.001})
    assert spoils.closed_where_acts_pct > 95.0 and not spoils.partly
    assert verdict([weak, within, spoils], NOMINAL, {}, 0.006) == "unexplained"


def test_an_explanation_ranks_first_then_a_partial_one() -> None:
    partial = _finished({"dynamic": 0.002, "reversal": 0.03, "steady": 0.001})
    whole = _finished({"dynamic": 0.002, "reversal": 0.002, "steady": 0.001})
    other = _finished({"dynamic": 0.019, "reversal": 0.029, "steady": 0.001})
    assert whole.qualifies and not whole.remainder_cells
    ranked = ranking_order([other, partial, whole])
    assert ranked[0] is whole and ranked[1] is partial and ranked[2] is other
    assert verdict([other, partial, whole], NOMINAL, {}, 0.006) == "explained"


def test_where_nothing_explains_the_gap_a_single_effect_leads_a_pair_that_did_not_earn_its_place() -> None:
    # a calibration pair a shade lower on held-out data than its effect alone, neither explaining
    single = _finished({"dynamic": 0.019, "reversal": 0.029, "steady": 0.001})
    pair = dataclasses.replace(
        _finished({"dynamic": 0.018, "reversal": 0.029, "steady": 0.001}),
        effects=("valve_dead_band", "sensor_bias_gain"),
    )
    assert not (single.qualifies or single.partly or pair.qualifies or pair.partly)
    assert pair.held_out.gap < single.held_out.gap
    assert ranking_order([pair, single]) == [single, pair]
    # one that explains still ranks first, pair or not
    whole = dataclasses.replace(
        _finished({"dynamic": 0.002, "reversal": 0.002, "steady": 0.001}),
        effects=("valve_dead_band", "sensor_bias_gain"),
    )
    assert ranking_order([single, pair, whole])[0] is whole


# an effect at its null, and the most likely effect ---------------------------------------------


def test_an_interval_holds_the_null_or_reaches_the_end_of_the_range_towards_it() -> None:
    assert holds_null(-0.5, 2.5, 0.0, (0.0, 10.0)) and not holds_null(0.5, 2.5, 0.0, (0.0, 10.0))
    # an inertance searched from 1e6 kg/m^4 up, its null (none) 0: the lowest value searched is the null
    assert holds_null(1.0e6, 5.0e7, 0.0, (1.0e6, 1.0e10))
    assert not holds_null(2.0e7, 5.0e7, 0.0, (1.0e6, 1.0e10))
    assert not holds_null(math.nan, 2.5, 0.0, (0.0, 10.0))  # no interval: it says nothing
    # nor does one as wide as the range searched (a cost the parameter does not move at the optimum)
    assert not holds_null(0.0, 10.0, 0.0, (0.0, 10.0))
    assert has_size({"gap_x": 3.2}, {"gap_x": (0.0, 10.0)}, MAGNITUDE)
    # a value at its null is no size, whatever its interval says
    assert not has_size({"gap_x": 0.0}, {"gap_x": (math.nan, math.nan)}, MAGNITUDE)
    assert has_size({"gap_x": 1.0}, {"gap_x": (math.nan, math.nan)}, MAGNITUDE)
    assert not has_size({"gap_x": 1.0}, {"gap_x": (-0.2, 2.2)}, MAGNITUDE)
    assert has_size({"gap_x": 1.0}, {"gap_x": (0.2, 1.8)}, MAGNITUDE)


def test_an_effect_whose_interval_holds_its_null_explains_nothing_and_ranks_after_every_sized_one() -> None:
    # a better held-out gap than the sized one, neither explaining, with an interval that holds the
    # null (or a value at it): what its entry closes is the nominal parameters re-fitted beside it
    cells = {"dynamic": 0.011, "reversal": 0.017, "steady": 0.001}
    null = _finished(cells, ci=(-0.5, 2.5), effects=("bulk_modulus",))
    at_null = _finished(cells, value=0.0, ci=(0.0, 0.0), effects=("leakage_change",))
    sized = _finished({"dynamic": 0.013, "reversal": 0.0195, "steady": 0.001}, ci=(0.5, 1.5))
    for entry in (null, at_null):
        assert entry.closed_excess_pct > sized.closed_excess_pct and not entry.sized
        assert not (entry.qualifies or entry.partly)
        assert entry.held_out.gap < sized.held_out.gap
    assert sized.sized and not sized.within_tolerance
    ranked = ranking_order([null, at_null, sized])
    assert ranked[0] is sized and ranked[1:] == [null, at_null]
    result = verdict(ranked, NOMINAL, {}, 0.006)
    assert result == "unexplained"
    # it is not the most likely effect, and the sized one does not lead what the re-fit beside it closes
    assert most_likely(ranked, result, [], NOMINAL, 0.0025) is None
    assert most_likely([null, sized], result, [], NOMINAL, 0.0025) is None
    # alone, the sized one would be
    assert most_likely([sized], result, [], NOMINAL, 0.0025) is not None


# closes about 35 % in both regimes: more than a quarter, less than half, where it acts
LIKELY = {"dynamic": 0.013, "reversal": 0.0195, "steady": 0.001}


def test_an_effect_that_closes_much_but_not_enough_is_the_most_likely_with_its_own_figures() -> None:
    first = _finished(LIKELY, ci=(0.5, 1.5))
    other = _finished(
        {"dynamic": 0.018, "reversal": 0.027, "steady": 0.001}, ci=(0.5, 1.5), effects=("bulk_modulus",)
    )
    assert not (first.qualifies or first.partly)
    assert 100 * LIKELY_SHARE <= first.closed_excess_pct < 50.0
    assert first.closed_excess_pct - other.closed_excess_pct >= LIKELY_LEAD_PCT
    ranked = ranking_order([other, first])
    result = verdict(ranked, NOMINAL, {}, 0.006)
    likely = most_likely(ranked, result, indistinguishable(ranked, NOMINAL), NOMINAL, 0.0025)
    assert result == "unexplained" and likely is not None
    assert likely.effect == "valve_dead_band" and likely.next_effect == "bulk_modulus"
    assert likely.closes_pct == first.closed_excess_pct
    assert likely.leaves_pct == pytest.approx(100.0 - first.closed_excess_pct)
    assert [(c.signal, c.regime) for c in likely.leaves] == first.remainder_cells
    assert [c.excess for c in likely.leaves] == [
        first.held_out.cell_excess["speed_rad_s"][r] for r in ("dynamic", "reversal")
    ]
    assert sum(c.share_of_left for c in likely.leaves) == pytest.approx(1.0)


def test_no_most_likely_effect_where_it_closes_little_ties_with_another_or_is_within_tolerance() -> None:
    first = _finished(LIKELY, ci=(0.5, 1.5))
    close = _finished(
        {"dynamic": 0.0135, "reversal": 0.02, "steady": 0.001}, ci=(0.5, 1.5), effects=("bulk_modulus",)
    )
    assert first.closed_excess_pct - close.closed_excess_pct < LIKELY_LEAD_PCT
    assert most_likely([first, close], "unexplained", [], NOMINAL, 0.0025) is None
    # the data cannot tell the two apart
    assert most_likely([first], "unexplained", [["valve_dead_band", "bulk_modulus"]], NOMINAL, 0.0025) is None
    little = _finished({"dynamic": 0.017, "reversal": 0.026, "steady": 0.001}, ci=(0.5, 1.5))
    assert little.closed_excess_pct < 100 * LIKELY_SHARE
    assert most_likely([little], "unexplained", [], NOMINAL, 0.0025) is None
    within = _finished(LIKELY, value=0.05, ci=(0.02, 0.08))
    assert within.within_tolerance and most_likely([within], "unexplained", [], NOMINAL, 0.0025) is None
    # too little in absolute terms
    assert most_likely([first], "unexplained", [], NOMINAL, 1.0) is None
    # the verdict decides: an explanation, or a partial one, is told as such
    assert most_likely([first], "partly_explained", [], NOMINAL, 0.0025) is None
    assert most_likely([first], "unexplained", [], NOMINAL, 0.0025) is not None


# the span of a reading that barely moves --------------------------------------------------------


def test_a_supply_on_its_relief_valve_is_scored_against_its_level_not_its_narrow_range() -> None:
    rng = np.random.default_rng(7)
    t = np.arange(0.0, 8.0, 1.0e-3)
    # 60 bar on the relief valve, sagging 0.4 bar while the piston moves, a 0.03 bar transducer
    supply = 60.0 - 0.2 * (1.0 + np.sin(2.0 * np.pi * 0.5 * t))
    measured = supply + rng.normal(0.0, 0.03, t.size)
    model = supply + 0.008  # 8 mbar off: a quarter of the transducer's noise
    span = signal_range(measured)
    assert span == LEVEL_SHARE * float(np.max(np.abs(measured)))
    gap = nrmse(measured, model)
    floor = noise_floor(measured)
    assert excess(gap, floor) < 0.006  # no gap, where the 0.5 bar range made it one
    narrow = float(np.ptp(measured))
    assert excess(nrmse(measured, model, narrow), noise_floor(measured, narrow)) > 0.006
    # a 1 bar model error on the same supply is still a gap
    assert excess(nrmse(measured, supply + 1.0), floor) > 0.1


def test_a_reading_that_moves_keeps_its_own_range() -> None:
    speed = np.linspace(-40.0, 80.0, 500)
    pressure = np.linspace(50.0, 54.0, 500)  # 4 bar of 54: more than 5 % of its level
    assert signal_range(speed) == float(np.ptp(speed))
    assert signal_range(pressure) == float(np.ptp(pressure))
    assert signal_range(np.zeros(10)) == 1.0
    assert signal_range(np.array([])) == 1.0


def test_a_position_is_scored_against_its_range_however_far_from_zero_it_is_held() -> None:
    t = np.arange(0.0, 4.0, 1.0e-3)
    # a piston held at 150 mm, moving +-1.5 mm in a limit cycle; the model misses the cycle's size
    position = 150.0 + 1.5 * np.sin(2.0 * np.pi * 1.0 * t)
    model = 150.0 + 1.0 * np.sin(2.0 * np.pi * 1.0 * t)
    assert signal_range(position, "position_mm") == pytest.approx(3.0, rel=1e-6)
    gap = nrmse(position, model, name="position_mm")
    assert gap == pytest.approx(0.5 / np.sqrt(2.0) / 3.0, rel=1e-3)  # 11.8 % of its 3 mm
    assert noise_floor(position, name="position_mm") < 1e-3
    # the same numbers as a pressure, whose zero is physical, are scored against 5 % of the level
    assert signal_range(position, "p_a_bar") == pytest.approx(LEVEL_SHARE * 151.5, rel=1e-6)
    assert nrmse(position, model, name="p_a_bar") < 0.5 * gap
    assert not has_level("position_mm") and not has_level("angle_rad") and not has_level("x_piston_m")
    assert has_level("speed_rad_s") and has_level("velocity_mm_s") and has_level("force_N")
    assert has_level("torque_Nm") and has_level("valve_current_mA") and has_level("")
