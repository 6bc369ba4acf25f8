"""The shipped plans in simulated time: the reference controller passes them, and each
deliberately bad controller (``hil_plant.acceptance.testing_controllers``) fails what its defect
should make it fail, and nothing that its defect leaves alone."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

from hil_plant.acceptance.plan import load_plan
from hil_plant.acceptance.runner import CriterionResult, PlanResult, run_plan
from hil_plant.acceptance.session import HilSession
from hil_plant.config import config_dir

PLANS = config_dir() / "acceptance"
BAD = "hil_plant.acceptance.testing_controllers:"
HIGH_GAIN = BAD + "HighGainController"
NO_ANTI_WINDUP = BAD + "NoAntiWindupController"
IGNORES_SAFE_STATE = BAD + "IgnoresSafeStateController"
# The criteria an oscillating loop cannot meet, and those it has nothing to do with.
TRACKING = {"settling_time_s", "recovery_time_s", "steady_state_error", "iae", "ise"}
UNRELATED_TO_OSCILLATION = {"pressure_limit_bar", "no_rx_timeout", "time_to_safe_state_s"}


def needs_fault_scripts(plan: str) -> None:
    if plan == "hst_faults.yaml":
        pytest.importorskip("hil_plant.faults.script", reason="fault steps need hil_plant.faults")


@functools.cache
def outcome(plan_name: str, controller: str) -> PlanResult:
    plan = load_plan(PLANS / plan_name)
    with HilSession(plan.config, controller=controller, signal=plan.signal) as session:
        return run_plan(plan, session)


def failed_paths(result: PlanResult) -> set[str]:
    return {c.path + "." + c.name if c.step_index is None else c.path for c in result.failures}


@pytest.mark.parametrize("plan", ["hst_speed.yaml", "cylinder_position.yaml", "hst_faults.yaml"])
def test_reference_controller_passes_the_shipped_plans(plan: str) -> None:
    needs_fault_scripts(plan)
    result = outcome(plan, "reference")
    assert result.passed, "\n".join(
        f"{c.path}: {c.value} vs {c.limit_text}: {c.detail}" for c in result.failures
    )
    summary = result.summary
    assert summary["state"] == "Running"
    assert summary["problems"]["internal_errors"] == 0
    assert summary["recording_errors"] == 0


def test_no_anti_windup_fails_only_the_recovery_from_saturation() -> None:
    # The integral grows while the valve sits at 15 mA (step 8: Rpl 6e10 at 85 rad/s); when the
    # load goes back the speed surges by 60 rad/s and is late back in the band. Below saturation
    # it is the reference PI: every other step passes.
    result = outcome("hst_speed.yaml", NO_ANTI_WINDUP)
    assert failed_paths(result) == {"steps[8].criteria.max_deviation", "steps[8].criteria.recovery_time_s"}


def test_no_anti_windup_passes_the_fault_plan() -> None:
    needs_fault_scripts("hst_faults.yaml")
    assert outcome("hst_faults.yaml", NO_ANTI_WINDUP).passed


def test_ignoring_the_safe_state_fails_only_the_recovery_after_the_link_loss() -> None:
    needs_fault_scripts("hst_faults.yaml")
    # While the command is lost the plant is Safe and the valve at 0 mA; integrating on through it
    # winds the integral up, and the speed overshoots when the command comes back. The plant's own
    # safe state is reached just as fast (it does not depend on the controller).
    result = outcome("hst_faults.yaml", IGNORES_SAFE_STATE)
    assert failed_paths(result) == {"steps[0].criteria.overshoot_pct"}
    safe = next(c for c in result.all_criteria if c.name == "time_to_safe_state_s")
    assert safe.passed and safe.value == pytest.approx(0.002, abs=0.0015)


def test_ignoring_the_safe_state_passes_the_plan_without_faults() -> None:
    assert outcome("hst_speed.yaml", IGNORES_SAFE_STATE).passed


@pytest.mark.parametrize("plan", ["hst_speed.yaml", "cylinder_position.yaml"])
def test_high_gain_fails_every_tracking_criterion_and_no_unrelated_one(plan: str) -> None:
    result = outcome(plan, HIGH_GAIN)
    tracking = [c for c in result.all_criteria if c.name in TRACKING]
    assert tracking and all(not c.passed for c in tracking), [c.path for c in tracking if c.passed]
    unrelated = [c for c in result.all_criteria if c.name in UNRELATED_TO_OSCILLATION]
    assert unrelated and all(c.passed for c in unrelated), [c.path for c in unrelated if not c.passed]
    # A stiff loop is fast: its rise times are not what fails it.
    rises = [c for c in result.all_criteria if c.name == "rise_time_s" and c.passed]
    assert rises


def test_high_gain_is_caught_by_the_fault_plan_too() -> None:
    needs_fault_scripts("hst_faults.yaml")
    result = outcome("hst_faults.yaml", HIGH_GAIN)
    assert {c.name for c in result.failures} >= {"recovery_time_s", "steady_state_error"}
    assert all(c.passed for c in result.all_criteria if c.name in UNRELATED_TO_OSCILLATION)


def test_an_overshoot_on_a_step_never_reached_is_not_applicable_and_counted_apart() -> None:
    # The high-gain loop rings around 50 rad/s and never reaches 90 % of the 50 -> 70 rad/s step:
    # its rise time fails, and the overshoot there says nothing (it never exceeds 70), so the row
    # is neither a green 0 % nor a failure.
    result = outcome("hst_speed.yaml", HIGH_GAIN)
    by_step: dict[int | None, dict[str, CriterionResult]] = {}
    for c in result.all_criteria:
        by_step.setdefault(c.step_index, {})[c.name] = c
    unreached = [
        s
        for s, rows in by_step.items()
        if "rise_time_s" in rows and not math.isfinite(rows["rise_time_s"].value)
    ]
    assert unreached, "the high-gain loop should miss at least one step's 90 %"
    for s in unreached:
        rows = by_step[s]
        assert rows["rise_time_s"].failed
        if "overshoot_pct" in rows and rows["overshoot_pct"].detail.startswith("not applicable"):
            overshoot = rows["overshoot_pct"]
            assert not overshoot.applicable and not overshoot.failed and overshoot.verdict == "n/a"
    skipped = result.not_applicable
    assert skipped and all(c.name == "overshoot_pct" for c in skipped)
    assert result.criteria_count().endswith(f", {len(skipped)} not applicable")
    total, failed = len(result.all_criteria), len(result.failures)
    assert result.criteria_count().startswith(f"{total - failed - len(skipped)} of {total - len(skipped)} ")
    assert result.as_dict()["criteria_not_applicable"] == len(skipped)
    # every row is one of the three, and the not-applicable ones are neither of the other two
    assert {c.verdict for c in result.all_criteria} == {"pass", "fail", "n/a"}
    assert not {id(c) for c in skipped} & {id(c) for c in result.failures}


def test_the_symptoms_name_the_high_gain_limit_cycle_at_the_frequency_its_peaks_count() -> None:
    from hil_plant.acceptance.symptoms import response_symptoms, symptom_line

    result = outcome("hst_speed.yaml", HIGH_GAIN)
    found = {s.step_index: {x.kind: x for x in s.symptoms} for s in response_symptoms(result)}
    cycles = {i: kinds["oscillation"] for i, kinds in found.items() if "oscillation" in kinds}
    assert len(cycles) >= 5, found
    checked = 0
    trace = result.trace
    for step in result.steps:
        in_step = (trace.time_s >= step.start_s) & (trace.time_s <= step.end_s)
        if step.spec.index not in cycles or np.unique(trace["setpoint"][in_step]).size != 1:
            continue  # a step at one setpoint throughout: its second half is where the cycle is read
        # an independent count: the speed's local maxima above its trend over the step's second half
        keep = (trace.time_s >= 0.5 * (step.start_s + step.end_s)) & (trace.time_s <= step.end_s)
        t = trace.time_s[keep]
        y = trace["speed_rad_s"][keep]
        y = y - np.polyval(np.polyfit(t, y, 1), t)
        peaks = np.flatnonzero((y[1:-1] > y[:-2]) & (y[1:-1] >= y[2:]) & (y[1:-1] > 0.0)) + 1
        counted_Hz = peaks.size / (0.5 * (step.end_s - step.start_s))
        assert cycles[step.spec.index].frequency_Hz == pytest.approx(counted_Hz, rel=0.15), step.spec.name
        swing = (np.percentile(y, 98) - np.percentile(y, 2)) / 2.0
        assert cycles[step.spec.index].amplitude == pytest.approx(swing, rel=0.3)
        checked += 1
    assert checked >= 2
    assert symptom_line(result).startswith("speed_rad_s oscillates at ")
    # the windup controller rails the valve in the saturating step and does not oscillate
    windup = response_symptoms(outcome("hst_speed.yaml", NO_ANTI_WINDUP))
    kinds = {x.kind for s in windup for x in s.symptoms}
    assert "saturation" in kinds and not kinds & {"oscillation", "unstable"}
    # a passing run has no symptom to tell
    assert response_symptoms(outcome("hst_speed.yaml", "reference")) == []
    assert symptom_line(outcome("hst_speed.yaml", "reference")) == ""
