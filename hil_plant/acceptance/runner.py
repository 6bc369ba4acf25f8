"""Run a plan on a ``HilSession`` and judge every criterion: the verdicts of ``hil-plant accept``.

The pre-roll (``settle_s``) runs at the initial setpoint and loads and is not judged; then each
step's actions start at the step's first frame and the step runs its ``duration_s``. Everything is
judged afterwards, on the recording (``Trace``): the response ``y`` is the plant's true reading,
the setpoint ``r`` what the bench sent, the fault instants the fault scripts' own start and end
events. A criterion whose value is undefined (a level never reached, a fault that never ended, a
response that never settles within the step) fails, and says why. One that asks a question the
response never posed is *not applicable*: an overshoot on an edge the response never reached (90 %
of the step, as the rise time reads it) says nothing about the overshoot, and a green 0 % there
would hide the miss the rise time reports. Such a row counts neither as passed nor as failed; the
summaries count it apart.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hil_plant.acceptance.metrics import disturbance_metrics, first_time, integral_errors, response_metrics
from hil_plant.acceptance.plan import CriterionSpec, Plan, StepSpec, criterion_unit, signal_unit
from hil_plant.acceptance.session import HilSession, Trace

__all__ = ["CriterionResult", "PlanResult", "StepResult", "evaluate_plan", "run_plan", "watched_signals"]

#: A response that starts closer than this to its target (fraction of the target's magnitude, or
#: of 1 for a zero target) has no step to read rise, overshoot and settling from.
MIN_STEP_FRACTION = 1e-3


@dataclass
class CriterionResult:
    """One criterion's verdict: one JUnit testcase."""

    name: str
    path: str
    limit: float
    limit_text: str
    value: float
    unit: str
    passed: bool
    detail: str
    step_index: int | None = None
    step_name: str = "plan"
    duration_s: float = 0.0
    #: the recorded signals the criterion reads (``watched_signals``)
    signals: tuple[str, ...] = ()
    #: readings of the same kind the plan's ``signals`` list leaves out (pressures not watched)
    unwatched: tuple[str, ...] = ()
    #: False where the criterion asks what the response never posed (module docstring)
    applicable: bool = True

    @property
    def failed(self) -> bool:
        """Missed: an applicable criterion that did not pass."""
        return self.applicable and not self.passed

    @property
    def verdict(self) -> str:
        """``pass``, ``fail`` or ``n/a``."""
        if not self.applicable:
            return "n/a"
        return "pass" if self.passed else "fail"

    def as_dict(self) -> dict[str, Any]:
        return {
            "criterion": self.name,
            "path": self.path,
            "signals": list(self.signals),
            "unwatched": list(self.unwatched),
            "limit": self.limit,
            "limit_text": self.limit_text,
            "value": self.value if math.isfinite(self.value) else None,
            "unit": self.unit,
            "passed": self.passed if self.applicable else None,  # null: neither passed nor failed
            "verdict": self.verdict,
            "detail": self.detail,
            "step": self.step_index,
            "step_name": self.step_name,
        }


@dataclass
class StepResult:
    spec: StepSpec
    start_s: float
    end_s: float
    edges: list[tuple[float, float, float]] = field(default_factory=list)  # (at_s, end_s, target)
    event_s: float | None = None  # load change or fault end: where the recovery is read from
    fault_start_s: float | None = None
    fault_end_s: float | None = None
    criteria: list[CriterionResult] = field(default_factory=list)
    wall_s: float = 0.0

    @property
    def passed(self) -> bool:
        return not any(c.failed for c in self.criteria)

    def as_dict(self) -> dict[str, Any]:
        return {
            "index": self.spec.index,
            "name": self.spec.name,
            "actions": self.spec.describe_actions(),
            "start_s": round(self.start_s, 9),
            "end_s": round(self.end_s, 9),
            "edges_s": [round(e[0], 9) for e in self.edges],
            "event_s": self.event_s,
            "fault_start_s": self.fault_start_s,
            "fault_end_s": self.fault_end_s,
            "passed": self.passed,
            "criteria": [c.as_dict() for c in self.criteria],
        }


@dataclass
class PlanResult:
    plan: Plan
    mode: dict[str, Any]
    steps: list[StepResult]
    criteria: list[CriterionResult]
    trace: Trace
    fault_events: list[dict[str, Any]]
    summary: dict[str, Any]
    wall_s: float
    started_at: str

    @property
    def all_criteria(self) -> list[CriterionResult]:
        return [*(c for s in self.steps for c in s.criteria), *self.criteria]

    @property
    def passed(self) -> bool:
        return not any(c.failed for c in self.all_criteria)

    @property
    def failures(self) -> list[CriterionResult]:
        return [c for c in self.all_criteria if c.failed]

    @property
    def not_applicable(self) -> list[CriterionResult]:
        return [c for c in self.all_criteria if not c.applicable]

    def criteria_count(self) -> str:
        """``N of M criteria passed`` over the applicable ones, and how many were not applicable."""
        total = len(self.all_criteria)
        skipped = len(self.not_applicable)
        passed = total - len(self.failures) - skipped
        return f"{passed} of {total - skipped} criteria passed" + (
            f", {skipped} not applicable" if skipped else ""
        )

    def as_dict(self) -> dict[str, Any]:
        return {
            "plan": self.plan.name,
            "file": self.plan.path,
            "description": self.plan.description,
            "plant": self.plan.plant,
            "config": self.plan.config.path,
            "signal": self.plan.signal,
            "mode": self.mode,
            "started_at": self.started_at,
            "wall_s": round(self.wall_s, 3),
            "verdict": "pass" if self.passed else "fail",
            "criteria_total": len(self.all_criteria),
            "criteria_failed": len(self.failures),
            "criteria_not_applicable": len(self.not_applicable),
            "steps": [s.as_dict() for s in self.steps],
            "plan_criteria": [c.as_dict() for c in self.criteria],
            "fault_events": self.fault_events,
            "loop": self.summary,
        }


ProgressFn = Callable[[int, str, float], None]


def run_plan(plan: Plan, session: HilSession, progress: ProgressFn | None = None) -> PlanResult:
    """Run ``plan`` on ``session`` (not closed here) and judge it."""
    started_at = time.strftime("%Y-%m-%dT%H:%M:%S")
    wall_start = time.monotonic()
    if progress is not None:
        progress(0, "settle", 0.0)
    session.setpoint(plan.initial_setpoint)
    if plan.initial_load:
        session.load(**plan.initial_load)
    session.run(plan.settle_s)
    windows: list[tuple[StepSpec, float, float, float]] = []
    for step in plan.steps:
        if progress is not None:
            progress(step.index, step.name, time.monotonic() - wall_start)
        began = time.monotonic()
        start_s = session.now_s
        if step.setpoint is not None:
            session.program(step.setpoint, step.duration_s)
        if step.load:
            session.load(**step.load)
        if step.faults is not None:
            session.hooks.attach(step.faults.hooks(session.config), start_s, step.label)
        session.run(step.duration_s)
        windows.append((step, start_s, session.now_s, time.monotonic() - began))
    if progress is not None:
        progress(len(plan.steps), "judging", time.monotonic() - wall_start)
    summary = session.summary()
    result = evaluate_plan(plan, session, windows, summary)
    result.wall_s = time.monotonic() - wall_start
    result.started_at = started_at
    return result


def evaluate_plan(
    plan: Plan,
    session: HilSession,
    windows: list[tuple[StepSpec, float, float, float]],
    summary: dict[str, Any],
) -> PlanResult:
    trace = session.trace
    events = session.hooks.events()
    unit = signal_unit(plan.signal)
    steps: list[StepResult] = []
    for step, start_s, end_s, wall_s in windows:
        result = StepResult(step, start_s, end_s, wall_s=wall_s)
        _locate(result, session, events)
        for criterion in step.criteria:
            result.criteria.append(judge(criterion, result, plan, trace, unit))
        steps.append(result)
    first = windows[0][1] if windows else 0.0
    last = windows[-1][2] if windows else session.now_s
    whole = StepResult(StepSpec(-1, "plan", last - first, "criteria"), first, last)
    plan_criteria = []
    for criterion in plan.criteria:
        verdict = judge(criterion, whole, plan, trace, unit)
        verdict.step_index = None
        verdict.step_name = "plan"
        plan_criteria.append(verdict)
    mode = {
        "simulated_time": session.simulated_time,
        "interface": session.interface,
        "channel": session.channel,
        "controller": _controller_name(session.controller),
    }
    return PlanResult(plan, mode, steps, plan_criteria, trace, events, summary, 0.0, "")


def _controller_name(controller: Any) -> str:
    if controller is None:
        return "external (on the bus)"
    kind = type(controller)
    return f"{kind.__module__}:{kind.__qualname__}"


def _locate(result: StepResult, session: HilSession, events: list[dict[str, Any]]) -> None:
    """The step's setpoint edges, its load change and its fault's start and end."""
    step = result.spec
    start, end = result.start_s, result.end_s
    log = session.bench.setpoint_log
    if step.setpoint is not None and step.setpoint.edge_s(0) is not None:
        previous = None
        sends = []
        for t, value in log:
            if t < start - 1e-9:
                previous = value
                continue
            if t >= end - 1e-9:
                break
            sends.append((t, value))
        edge_list: list[tuple[float, float]] = []
        for t, value in sends:
            if previous is None or value != previous:
                edge_list.append((t, value))
            previous = value
        for k, (t, value) in enumerate(edge_list):
            seg_end = edge_list[k + 1][0] if k + 1 < len(edge_list) else end
            result.edges.append((t, seg_end, value))
    if step.faults is not None:
        mine = [e for e in events if e.get("step") == step.label]
        starts = [float(e["t_s"]) for e in mine if e.get("event") == "start"]
        ends = [float(e["t_s"]) for e in mine if e.get("event") == "end" and float(e["t_s"]) <= end + 1e-9]
        result.fault_start_s = min(starts) if starts else None
        result.fault_end_s = max(ends) if ends else None
        result.event_s = result.fault_end_s
    elif step.load:
        result.event_s = start


def _fail(
    criterion: CriterionSpec, step: StepResult, unit: str, why: str, value: float = math.nan
) -> CriterionResult:
    return _result(criterion, step, unit, value, False, why)


def _not_applicable(criterion: CriterionSpec, step: StepResult, unit: str, why: str) -> CriterionResult:
    result = _result(criterion, step, unit, math.nan, False, why)
    result.applicable = False
    return result


def _result(
    criterion: CriterionSpec, step: StepResult, unit: str, value: float, passed: bool, detail: str
) -> CriterionResult:
    crit_unit = criterion_unit(criterion, unit)
    return CriterionResult(
        criterion.name,
        criterion.path,
        criterion.limit,
        criterion.describe_limit(crit_unit),
        value,
        crit_unit,
        passed,
        detail,
        step.spec.index,
        step.spec.name,
        step.wall_s,
    )


def _verdict(
    criterion: CriterionSpec, step: StepResult, unit: str, value: float, detail: str
) -> CriterionResult:
    if not math.isfinite(value):
        return _fail(criterion, step, unit, detail or "undefined")
    return _result(criterion, step, unit, value, value <= criterion.limit + 1e-12, detail)


def _all_pressures(plan: Plan) -> tuple[str, ...]:
    """Every pressure the rig reads: the plant's readings whose canonical name ends in ``_bar``."""
    return tuple(n for n in plan.config.model.output_names if n.endswith("_bar"))


def _pressure_names(criterion: CriterionSpec, plan: Plan) -> tuple[str, ...]:
    return criterion.signals or _all_pressures(plan)


def watched_signals(criterion: CriterionSpec, plan: Plan) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(the recorded signals a criterion reads, the pressures its plan's ``signals`` list leaves out).

    A report row names them: a pressure limit that passes on the supply side says so, and says
    which pressures it did not look at.
    """
    if criterion.name in ("peak_pressure_bar", "pressure_limit_bar"):
        names = _pressure_names(criterion, plan)
        return names, tuple(n for n in _all_pressures(plan) if n not in names)
    if criterion.name == "time_to_safe_state_s":
        return ("plant_state",), ()
    if criterion.name == "no_rx_timeout":
        return ("rx_timeout",), ()
    return (plan.signal, "setpoint"), ()


def _segments(step: StepResult, trace: Trace, plan: Plan) -> list[tuple[float, float, float]]:
    """(from_s, end_s, target) of the step responses a step has: its edges, else its recovery."""
    if step.edges:
        return step.edges
    if step.event_s is None:
        return []
    setpoint = trace["setpoint"]
    after = trace.time_s >= step.event_s
    target = float(setpoint[after][0]) if np.any(after) else math.nan
    return [(step.event_s, step.end_s, target)]


def judge(criterion: CriterionSpec, step: StepResult, plan: Plan, trace: Trace, unit: str) -> CriterionResult:
    """The verdict of one criterion on one step (or on the whole run, for plan-wide criteria)."""
    result = _judge(criterion, step, plan, trace, unit)
    result.signals, result.unwatched = watched_signals(criterion, plan)
    in_step = (trace.time_s >= step.start_s - 1e-9) & (trace.time_s <= step.end_s + 1e-9)
    if result.unwatched and np.any(in_step):
        # a pass on the supply side must not hide what the other side did: its peaks, unjudged
        peaks = ", ".join(f"{n} {float(np.max(trace[n][in_step])):.1f} bar" for n in result.unwatched)
        result.detail = "; ".join(filter(None, (result.detail, f"not watched, peak {peaks}")))
    return result


def _judge(
    criterion: CriterionSpec, step: StepResult, plan: Plan, trace: Trace, unit: str
) -> CriterionResult:
    name = criterion.name
    time_s = trace.time_s
    in_step = (time_s >= step.start_s - 1e-9) & (time_s <= step.end_s + 1e-9)
    if not np.any(in_step):
        return _fail(criterion, step, unit, "nothing recorded in the step")
    y = trace[plan.signal]
    r = trace["setpoint"]
    if name in ("rise_time_s", "overshoot_pct", "settling_time_s"):
        segments = _segments(step, trace, plan)
        if not segments:
            return _fail(criterion, step, unit, "no setpoint step, and no recovery (the fault did not end)")
        values = []
        unreached = 0
        for seg_start, seg_end, target in segments:
            initial = float(np.interp(seg_start, time_s, y))
            if abs(target - initial) < MIN_STEP_FRACTION * max(abs(target), 1.0):
                return _fail(criterion, step, unit, f"the response starts at its target ({target:g} {unit})")
            m = response_metrics(
                time_s, y, seg_start, target, end_s=seg_end, setpoint=r, band_pct=criterion.band_pct
            )
            if name == "overshoot_pct" and not math.isfinite(m.rise_time_s):
                unreached += 1  # no overshoot to read on an edge never reached
                continue
            values.append({"rise_time_s": m.rise_time_s, "overshoot_pct": m.overshoot_pct,
                           "settling_time_s": m.settling_time_s}[name])  # fmt: skip
        if not values:
            edges = "the step" if len(segments) == 1 else f"any of its {len(segments)} edges"
            return _not_applicable(criterion, step, unit, f"not applicable: never reaches 90 % of {edges}")
        worst = max(values, key=lambda v: math.inf if not math.isfinite(v) else v)
        if len(values) > 1:
            shown = ", ".join(_fmt(v) for v in values)
            detail = f"worst of {len(values)} edges ({shown})"
        else:
            detail = "from the recovery's start" if not step.edges else ""
        if unreached:
            detail = "; ".join(filter(None, (detail, f"{unreached} edge(s) never reached, not read")))
        if not math.isfinite(worst):
            why = {"rise_time_s": "never reaches 90 % of the step",
                   "settling_time_s": "not settled in the band by the end of the step",
                   "overshoot_pct": "undefined"}[name]  # fmt: skip
            return _fail(criterion, step, unit, f"{why}; {detail}" if detail else why)
        return _verdict(criterion, step, unit, worst, detail)
    if name == "steady_state_error":
        ends = [seg_end for _, seg_end, _ in step.edges] or [step.end_s]
        errors = []
        for seg_end in ends:
            tail = (time_s >= seg_end - criterion.window_s - 1e-9) & (time_s <= seg_end + 1e-9)
            errors.append(abs(float(np.mean(r[tail] - y[tail]))) if np.any(tail) else math.nan)
        worst = max(errors, key=lambda v: math.inf if not math.isfinite(v) else v)
        detail = f"mean over the last {criterion.window_s:g} s" + (
            f" of {len(ends)} edges" if len(ends) > 1 else ""
        )
        return _verdict(criterion, step, unit, worst, detail)
    if name in ("iae", "ise"):
        iae, ise = integral_errors(time_s[in_step], (r - y)[in_step])
        return _verdict(
            criterion, step, unit, iae if name == "iae" else ise, f"over {step.end_s - step.start_s:g} s"
        )
    if name == "max_deviation":
        window = in_step & (time_s >= step.start_s + criterion.after_s - 1e-9)
        deviation = np.abs(r - y)[window]
        if deviation.size == 0:
            return _fail(criterion, step, unit, "nothing recorded after after_s")
        k = int(np.argmax(deviation))
        at = float(time_s[window][k] - step.start_s)
        return _verdict(criterion, step, unit, float(deviation[k]), f"at {at:.3f} s into the step")
    if name in ("peak_pressure_bar", "pressure_limit_bar"):
        names = _pressure_names(criterion, plan)
        peaks = {n: float(np.max(trace[n][in_step])) for n in names}
        worst_name = max(peaks, key=lambda n: peaks[n])
        peak = peaks[worst_name]
        if name == "peak_pressure_bar":
            return _verdict(criterion, step, unit, peak, f"{worst_name}")
        over = np.zeros(int(np.sum(in_step)), dtype=bool)
        for n in names:
            over |= trace[n][in_step] > criterion.limit
        count = int(np.sum(over))
        if count:
            first_s = float(time_s[in_step][int(np.argmax(over))])
            return _fail(
                criterion,
                step,
                unit,
                f"{count} frames over, first at t = {first_s:.3f} s ({worst_name})",
                peak,
            )
        return _result(criterion, step, unit, peak, True, f"peak {peak:.2f} bar ({worst_name})")
    if name == "recovery_time_s":
        if step.event_s is None:
            return _fail(criterion, step, unit, "the fault did not end within the step")
        after = time_s >= step.event_s
        reference = float(np.nanmax(np.abs(r[after & in_step]))) if np.any(after & in_step) else math.nan
        band = criterion.band if criterion.band is not None else criterion.band_pct / 100.0 * reference
        recovery = disturbance_metrics(time_s, y, r, step.event_s, band, end_s=step.end_s)
        source = "the fault's end" if step.spec.faults is not None else "the load change"
        worst_s = recovery.max_deviation_time_s
        detail = f"from {source}; largest deviation {recovery.max_deviation:.3g} {unit} at {worst_s:.3f} s"
        if not math.isfinite(recovery.recovery_time_s):
            return _fail(
                criterion,
                step,
                unit,
                f"not back in the band (+-{band:.3g} {unit}) by the step's end; {detail}",
            )
        return _verdict(criterion, step, unit, recovery.recovery_time_s, detail)
    if name == "time_to_safe_state_s":
        if step.fault_start_s is None:
            return _fail(criterion, step, unit, "no fault of the step started")
        frame_time = trace.frame_time_s
        state = trace["plant_state"]
        reached = np.isin(state, np.asarray(criterion.states, dtype=np.float64)) & (
            frame_time <= step.end_s + 1e-9
        )
        value = first_time(frame_time, reached, step.fault_start_s)
        if not math.isfinite(value):
            return _fail(criterion, step, unit, "the plant never reached the safe state in the step")
        return _verdict(criterion, step, unit, value, f"fault started at t = {step.fault_start_s:.3f} s")
    if name == "no_rx_timeout":
        frames = float(np.sum(trace["rx_timeout"][in_step] > 0.5))
        detail = (
            ""
            if frames == 0
            else f"first at t = {float(time_s[in_step][np.argmax(trace['rx_timeout'][in_step] > 0.5)]):.3f} s"
        )
        return _verdict(criterion, step, unit, frames, detail)
    raise AssertionError(f"criterion {name} has no judge")


def _fmt(value: float) -> str:
    return f"{value:.4g}" if math.isfinite(value) else "undefined"
