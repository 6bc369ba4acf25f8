"""A gap the screen calls drift: the screen lets the nominal parameters re-adjust, linearised, on its
few seconds of windows, and there they can mimic an effect that the re-fit on the whole fit data did
not take. In the benchmark's log from rest with a pressure transducer 5 % and 2 bar off, the supply
setting and the flow gain took the calibration's whole change on the one 2 s screen window, no
effect was fitted, and the verdict was ``unexplained`` with nothing ranked. With a gap left and
nothing worth fitting, the effects are screened again with the nominal parameters held.

Here the screen's first pass is made to find nothing (the mimicry needs the benchmark's full-length
logs, minutes of fitting): the second pass, and the fits after it, are the real ones.
"""

from __future__ import annotations

from typing import Any

import pytest
from gap_quick import QUICK

import hil_plant.gap.screening as diagnosis_module
from hil_plant.bench.gap_cases import Case, Hidden, run_case
from hil_plant.gap.screen import Candidate


def _first_pass_blind(monkeypatch: pytest.MonkeyPatch, passes: list[bool]) -> None:
    """The diagnosis's screen, its first pass (nominal parameters free) made to find nothing;
    ``passes`` records each call's ``hold_nominal``."""
    real = diagnosis_module.screen

    def screen(*args: Any, hold_nominal: bool = False, **kwargs: Any) -> list[Candidate]:
        passes.append(hold_nominal)
        found = real(*args, **{**kwargs, "hold_nominal": hold_nominal})
        if not hold_nominal:
            for candidate in found:
                candidate.explained = 0.0  # as if the nominal directions had taken every effect
        return found

    monkeypatch.setattr(diagnosis_module, "screen", screen)


def test_a_gap_the_screen_gives_to_drift_is_screened_again_with_the_nominal_parameters_held(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    passes: list[bool] = []
    _first_pass_blind(monkeypatch, passes)
    case = Case("sensor_bias_gain@1_rest", (Hidden("sensor_bias_gain", 1.0),), 15, "rest")
    result = run_case(case, 5.0, 3.0, QUICK)
    assert passes == [False, True]
    assert result.verdict == "explained" and result.ranking[0] == "sensor_bias_gain", result.ranking


def test_without_a_gap_the_screen_is_not_run_again(monkeypatch: pytest.MonkeyPatch) -> None:
    passes: list[bool] = []
    _first_pass_blind(monkeypatch, passes)
    result = run_case(Case("none/rest", (), 11, "rest"), 5.0, 3.0, QUICK)
    assert result.verdict == "no_gap"
    assert passes == [False]
