"""What ``hil-plant accept --report DIR`` writes: verdicts for CI, for a person, and for a program.

``DIR/junit.xml``
    One ``testsuite`` per plan, one ``testcase`` per criterion (``classname`` the plan and step,
    ``name`` the criterion and its limit), a ``failure`` for each criterion missed, in the Apache
    Ant JUnit format that Jenkins, GitLab and GitHub's test reporters read
    (``tests/files/junit_ant.xsd`` is the schema the tests hold it to).
``DIR/report.md``, ``DIR/report.html``
    The verdict, a table of every criterion (limit, value, pass/fail, why), and per step a plot of
    setpoint, response, pressures and valve command with the criterion bands drawn: the settling
    or recovery band, the overshoot limit, the time limits as vertical lines, the pressure limits.
    The plots are PNGs in ``DIR/plots/``, referenced from both reports.
``DIR/results.json``
    Everything above as data, with the fault events and the loop's summary.
``DIR/trace.csv``
    The recording, one row per plant frame (``hil_plant.acceptance.session.Trace``).
"""

from __future__ import annotations

import dataclasses
import html
import itertools
import json
import math
import re
import socket
import textwrap
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hil_plant.acceptance.symptoms import symptom_line

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from hil_plant.acceptance.runner import CriterionResult, PlanResult, StepResult
    from hil_plant.acceptance.session import Trace

__all__ = [
    "JUNIT_XML",
    "REPORT_HTML",
    "REPORT_MD",
    "RESULTS_JSON",
    "TRACE_CSV",
    "Band",
    "junit_document",
    "plot_window",
    "window_figure",
    "write_plan_report",
]

#: the anchor of the symptom line a failing report opens with
SYMPTOM_ANCHOR = "symptoms"
JUNIT_XML = "junit.xml"
REPORT_MD = "report.md"
REPORT_HTML = "report.html"
RESULTS_JSON = "results.json"
TRACE_CSV = "trace.csv"
PLOTS_DIR = "plots"
STATE_NAMES = {0: "Init", 1: "Running", 2: "Paused", 3: "Safe", 4: "Fault"}


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", text).strip("_").lower() or "step"


def _fmt(value: float, unit: str = "") -> str:
    if not math.isfinite(value):
        return "undefined"
    text = f"{value:.4g}"
    return f"{text} {unit}".strip()


def _json_safe(value: Any) -> Any:
    """JSON has no NaN: non-finite numbers become null, recursively."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    if isinstance(value, np.generic):
        return _json_safe(value.item())
    return value


# ------------------------------------------------------------------------------------------------
# JUnit


@dataclass
class JunitCase:
    classname: str
    name: str
    time_s: float
    failure: str | None = None
    message: str = ""
    skipped: str | None = None  # a criterion not applicable: why (the Ant schema's ``skipped``)


@dataclass
class JunitSuite:
    name: str
    package: str
    timestamp: str
    time_s: float
    cases: list[JunitCase] = field(default_factory=list)
    properties: dict[str, str] = field(default_factory=dict)
    system_out: str = ""


def junit_document(suites: Sequence[JunitSuite]) -> str:
    """The Ant JUnit XML of ``suites`` (``testsuites`` root; the attributes the Ant schema asks)."""
    root = ET.Element("testsuites")
    hostname = socket.gethostname() or "localhost"
    for index, suite in enumerate(suites):
        failures = sum(1 for c in suite.cases if c.failure is not None)
        element = ET.SubElement(
            root,
            "testsuite",
            {
                "package": suite.package,
                "id": str(index),
                "name": suite.name,
                "timestamp": suite.timestamp,
                "hostname": hostname,
                "tests": str(len(suite.cases)),
                "failures": str(failures),
                "errors": "0",
                "time": f"{max(suite.time_s, 0.0):.3f}",
            },
        )
        properties = ET.SubElement(element, "properties")
        for key, value in suite.properties.items():
            ET.SubElement(properties, "property", {"name": key, "value": value})
        for case in suite.cases:
            testcase = ET.SubElement(
                element,
                "testcase",
                {"name": case.name, "classname": case.classname, "time": f"{max(case.time_s, 0.0):.3f}"},
            )
            if case.failure is not None:
                failure = ET.SubElement(
                    testcase, "failure", {"message": case.message, "type": "CriterionFailed"}
                )
                failure.text = case.failure
            elif case.skipped is not None:
                ET.SubElement(testcase, "skipped", {"message": case.skipped, "type": "NotApplicable"})
        ET.SubElement(element, "system-out").text = suite.system_out
        ET.SubElement(element, "system-err").text = ""
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def plan_suite(result: PlanResult) -> JunitSuite:
    plan = result.plan
    suite = JunitSuite(
        name=plan.name,
        package="hil_plant.acceptance",
        timestamp=result.started_at,
        time_s=result.wall_s,
        properties={
            "plan": plan.path,
            "plant": plan.plant,
            "config": plan.config.path,
            "signal": plan.signal,
            "controller": str(result.mode.get("controller")),
            "simulated_time": str(result.mode.get("simulated_time")).lower(),
            "interface": str(result.mode.get("interface")),
            "channel": str(result.mode.get("channel")),
        },
    )
    for criterion in result.all_criteria:
        step = (
            "plan"
            if criterion.step_index is None
            else f"steps_{criterion.step_index:02d}_{_slug(criterion.step_name)}"
        )
        name = f"{criterion.name} {criterion.limit_text}"
        case = JunitCase(f"{plan.name}.{step}", name, criterion.duration_s)
        value = _fmt(criterion.value, criterion.unit)
        if not criterion.applicable:
            case.skipped = criterion.detail
        elif not criterion.passed:
            case.message = f"{criterion.name} = {value}, limit {criterion.limit_text}"
            case.failure = (
                f"{criterion.path}: {case.message}"
                + (f"\n{criterion.detail}" if criterion.detail else "")
                + f"\nwatches {_watches(criterion)}"
            )
        suite.cases.append(case)
    suite.system_out = "\n".join(
        f"{c.path}: {c.name} = {_fmt(c.value, c.unit)} ({_VERDICT_WORD[c.verdict]})"
        for c in result.all_criteria
    )
    return suite


# ------------------------------------------------------------------------------------------------
# plots


@dataclass(frozen=True)
class Band:
    """Something a criterion draws: ``kind`` band (low..high from t0 to t1), hline (at low), vline
    (at t0), on ``axis`` response or pressure."""

    kind: str
    label: str
    t0: float = 0.0
    t1: float = 0.0
    low: float = 0.0
    high: float = 0.0
    axis: str = "response"
    colour: str = ""


#: Traces take matplotlib's tab10 colours in turn, each its own, without its red (the limit lines'
#: colour) and grey (the setpoint's); limits and bands take colours outside that cycle (a limit line
#: must not read as one more trace), step boundaries black.
TRACE_COLOURS: tuple[str, ...] = ("C0", "C1", "C2", "C4", "C9", "C6", "C8", "C5")
BAND_COLOURS = {"response": "limegreen", "pressure": "darkred"}
BOUNDARY_COLOUR = "black"
CRITERION_COLOURS = {
    "rise_time_s": "darkgoldenrod",
    "overshoot_pct": "darkmagenta",
    "settling_time_s": "forestgreen",
    "recovery_time_s": "teal",
}


def plot_window(
    trace: Trace,
    signal: str,
    path: Path,
    title: str,
    start_s: float,
    end_s: float,
    bands: Sequence[Band] = (),
    command: str | None = None,
    boundaries: Sequence[tuple[float, str]] = (),
) -> Path:
    """``window_figure`` written to ``path`` (PNG)."""
    figure = window_figure(trace, signal, title, start_s, end_s, bands, command, boundaries)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path)
    return path


def window_figure(
    trace: Trace,
    signal: str,
    title: str,
    start_s: float,
    end_s: float,
    bands: Sequence[Band] = (),
    command: str | None = None,
    boundaries: Sequence[tuple[float, str]] = (),
) -> Figure:
    """Setpoint and response, pressures, command and plant state over ``[start_s, end_s]``.

    ``boundaries`` are the instants where steps begin (and the last one ends), with a short label
    (the step's number): a vertical line through every panel, the label at the top.
    """
    from matplotlib.figure import Figure

    keep = (trace.time_s >= start_s - 1e-9) & (trace.time_s <= end_s + 1e-9)
    t = trace.time_s[keep]
    figure = Figure(figsize=(11.5, 6.4), dpi=90)
    # fixed margins, the legends outside on the right: a layout engine and "best" legend places
    # cost most of a plot's time (they measure every text and search the data), and a legend
    # outside never hides the trace it names
    figure.subplots_adjust(left=0.075, right=0.70, top=0.94, bottom=0.085, hspace=0.14)
    response_ax, pressure_ax, command_ax = figure.subplots(3, 1, sharex=True, height_ratios=[3, 2, 1.4])
    colours = itertools.cycle(TRACE_COLOURS)
    response_ax.plot(t, trace["setpoint"][keep], color="0.35", lw=1.2, ls="--", label="setpoint (sent)")
    response_ax.plot(t, trace[signal][keep], color=next(colours), lw=1.5, label=signal)
    pressures = [n for n in trace.columns if n.endswith("_bar")]
    for name in pressures:
        pressure_ax.plot(t, trace[name][keep], lw=1.0, color=next(colours), label=name)
    for band in bands:
        ax = response_ax if band.axis == "response" else pressure_ax
        colour = band.colour or BAND_COLOURS.get(band.axis, "limegreen")
        if band.kind == "band":
            ax.fill_between(
                [band.t0, band.t1], band.low, band.high, color=colour, alpha=0.15, lw=0, label=band.label
            )
        elif band.kind == "hline":
            ax.hlines(band.low, band.t0, band.t1, colors=colour, linestyles=":", lw=1.2, label=band.label)
        elif band.kind == "vline":
            ax.axvline(band.t0, color=colour, ls=":", lw=1.2, label=band.label)
    if command is not None and command in trace:
        command_ax.plot(
            trace.frame_time_s[keep], trace[command][keep], color=next(colours), lw=1.0, label=command
        )
    state_ax = command_ax.twinx()
    state_ax.step(
        trace.frame_time_s[keep],
        trace["plant_state"][keep],
        where="post",
        color=next(colours),
        lw=0.9,
        label="plant state (right axis)",
    )
    state_ax.set_yticks(list(STATE_NAMES), list(STATE_NAMES.values()), fontsize=7)
    state_ax.set_ylim(-0.5, 4.5)
    for k, (at_s, label) in enumerate(boundaries):
        for ax in (response_ax, pressure_ax, command_ax):
            ax.axvline(
                at_s,
                color=BOUNDARY_COLOUR,
                lw=0.7,
                ls="-",
                alpha=0.6,
                label="step boundary" if ax is response_ax and k == 0 else None,
            )
        if label:
            response_ax.annotate(
                label,
                (at_s, 1.0),
                xycoords=("data", "axes fraction"),
                xytext=(2, -2),
                textcoords="offset points",
                va="top",
                fontsize=7,
            )
    response_ax.set_xlim(start_s, end_s)
    response_ax.set_title(title, fontsize=10)
    response_ax.set_ylabel(signal)
    pressure_ax.set_ylabel("pressure (bar)")
    command_ax.set_ylabel(command or "", fontsize=8)
    command_ax.set_xlabel("plant time (s)")
    outside = {"fontsize": 7, "loc": "upper left", "bbox_to_anchor": (1.075, 1.0), "borderaxespad": 0.0}
    for ax in (response_ax, pressure_ax):
        ax.grid(True, alpha=0.3)
        handles, labels = ax.get_legend_handles_labels()
        if handles:
            ax.legend(handles, [_legend_label(label) for label in labels], **outside)
    # the command and the plant state share a panel (two y axes): one legend for both
    command_ax.grid(True, alpha=0.3)
    handles, labels = command_ax.get_legend_handles_labels()
    state_handles, state_labels = state_ax.get_legend_handles_labels()
    both = [_legend_label(label) for label in labels + state_labels]
    command_ax.legend(handles + state_handles, both, **outside)
    return figure


def _legend_label(label: str) -> str:
    """A legend entry in lines of at most 38 characters: the legends sit in a margin of fixed width."""
    return "\n".join(textwrap.wrap(label, 38)) or label


def step_bands(step: StepResult, result: PlanResult) -> list[Band]:
    """The bands and limit lines the step's criteria stand for, in plant time."""
    trace = result.trace
    bands: list[Band] = []
    segments = step.edges or (
        [(step.event_s, step.end_s, float(np.interp(step.event_s, trace.time_s, trace["setpoint"])))]
        if step.event_s is not None
        else []
    )
    y = trace[result.plan.signal]
    for criterion in step.spec.criteria:
        name = criterion.name
        first = len(bands)
        for k, (t0, t1, target) in enumerate(
            segments if name in ("settling_time_s", "overshoot_pct", "rise_time_s") else []
        ):
            size = abs(target - float(np.interp(t0, trace.time_s, y)))
            if name == "settling_time_s":
                half = criterion.band_pct / 100.0 * size
                label = "" if k else f"settling band {criterion.band_pct:g} %"
                bands.append(Band("band", label, t0, t1, target - half, target + half))
                bands.append(
                    Band(
                        "vline",
                        f"settling limit {criterion.limit:g} s" if not k else "",
                        t0 + criterion.limit,
                    )
                )
            elif name == "overshoot_pct":
                direction = 1.0 if target >= float(np.interp(t0, trace.time_s, y)) else -1.0
                level = target + direction * criterion.limit / 100.0 * size
                bands.append(
                    Band("hline", f"overshoot limit {criterion.limit:g} %" if not k else "", t0, t1, level)
                )
            elif name == "rise_time_s":
                bands.append(
                    Band("vline", f"rise limit {criterion.limit:g} s" if not k else "", t0 + criterion.limit)
                )
        if name == "recovery_time_s" and step.event_s is not None:
            r = float(np.interp(step.end_s, trace.time_s, trace["setpoint"]))
            half = criterion.band if criterion.band is not None else criterion.band_pct / 100.0 * abs(r)
            bands.append(Band("band", "recovery band", step.event_s, step.end_s, r - half, r + half))
            bands.append(
                Band("vline", f"recovery limit {criterion.limit:g} s", step.event_s + criterion.limit)
            )
        if name == "time_to_safe_state_s" and step.fault_start_s is not None:
            bands.append(Band("vline", "fault start", step.fault_start_s, axis="pressure"))
        if name in ("peak_pressure_bar", "pressure_limit_bar"):
            bands.append(
                Band(
                    "hline",
                    f"{name} {criterion.limit:g}",
                    step.start_s,
                    step.end_s,
                    criterion.limit,
                    axis="pressure",
                )
            )
        # each criterion's lines in a colour of their own: a rise limit must not pass for a settling one
        colour = CRITERION_COLOURS.get(name, "")
        bands[first:] = [dataclasses.replace(b, colour=b.colour or colour) for b in bands[first:]]
    bands += plan_bands(result, step.start_s, step.end_s)
    if step.fault_start_s is not None and step.fault_end_s is not None:
        low, high = float(np.nanmin(y)), float(np.nanmax(y))
        bands.append(
            Band("band", "fault active", step.fault_start_s, step.fault_end_s, low, high, colour="0.6")
        )
    return bands


def plan_bands(result: PlanResult, start_s: float, end_s: float) -> list[Band]:
    """The plan-wide pressure limits over ``[start_s, end_s]``, each naming the pressures it watches."""
    bands = []
    for criterion in result.plan.criteria:
        if criterion.name == "pressure_limit_bar":
            on = ", ".join(criterion.signals) if criterion.signals else "every pressure"
            label = f"pressure limit {criterion.limit:g} bar ({on})"
            bands.append(
                Band("hline", label, start_s, end_s, criterion.limit, axis="pressure", colour="0.15")
            )
    return bands


# ------------------------------------------------------------------------------------------------
# Markdown and HTML


def _watches(c: CriterionResult) -> str:
    """The signals a criterion reads, and the pressures its plan left out: a pass says what it saw."""
    text = ", ".join(c.signals)
    if c.unwatched:
        text += f"; not {', '.join(c.unwatched)}"
    return text


def _where(c: CriterionResult) -> str:
    return "plan" if c.step_index is None else f"{c.step_index + 1}. {c.step_name}"


def _criterion_row(c: CriterionResult) -> tuple[str, str, str, str, str, str, str]:
    return (
        _where(c),
        c.name,
        _watches(c),
        c.limit_text,
        _fmt(c.value, c.unit) if c.applicable else "-",
        _VERDICT_WORD[c.verdict],
        c.detail,
    )


#: a criterion's verdict as the tables and logs write it: a miss stands out, a row that asks what
#: the response never posed is neither
_VERDICT_WORD = {"pass": "pass", "fail": "FAIL", "n/a": "n/a"}


VERDICT_HEADERS = ("step", "criterion", "watches", "limit", "value", "verdict", "note")


def step_anchor(step_index: int | None) -> str:
    """The id of a step's section (``step-3``); the whole run's for plan-wide criteria."""
    return "whole-run" if step_index is None else f"step-{step_index + 1}"


def plot_anchor(step_index: int | None) -> str:
    return "plot-whole-run" if step_index is None else f"plot-step-{step_index + 1}"


def _section(c: CriterionResult, overview: str | None) -> str:
    """Where a failure's link goes: its step's section; a plan-wide one's, the whole run's plot
    section, or the verdict table when there are no plots."""
    if c.step_index is None and not overview:
        return "verdicts"
    return step_anchor(c.step_index)


def _section_name(c: CriterionResult, overview: str | None) -> str:
    if c.step_index is not None:
        return "step"
    return "whole run" if overview else "verdicts"


def failure_line(c: CriterionResult) -> str:
    """One failing criterion as pytest's short summary has it: where, what, measured against limit."""
    line = f"FAILED {_where(c)} :: {c.name} - measured {_fmt(c.value, c.unit)}, limit: {c.limit_text}"
    line += f" (watches {_watches(c)})"
    return line + (f"; {c.detail}" if c.detail else "")


def _md_cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def loop_line(summary: dict[str, Any]) -> str:
    """How the plant loop itself did: a real-time verdict means little if the loop missed deadlines."""
    timing = summary.get("timing", {})
    supervision = summary.get("supervision", {})
    codec = summary.get("bus", {}).get("codec", {})
    return (
        f"plant loop: {summary.get('frames', 0)} frames at {summary.get('rate_hz', 0):g} Hz, "
        f"{timing.get('overruns', 0)} overruns ({timing.get('skipped_frames', 0)} frames skipped), "
        f"{supervision.get('rx_timeouts', 0)} RX timeouts, {codec.get('rejected', 0)} frames rejected, "
        f"final state {summary.get('state', '?')}"
    )


def render_markdown(result: PlanResult, plots: dict[int, str], overview: str | None) -> str:
    plan = result.plan
    verdict = "PASS" if result.passed else "FAIL"
    failed = len(result.failures)
    mode = result.mode
    symptoms = symptom_line(result)
    lines = [f"# Acceptance: {plan.name} - {verdict}", ""]
    if symptoms:
        lines += [f'<a id="{SYMPTOM_ANCHOR}"></a>', "", f"**What the response shows:** {symptoms}", ""]
    lines += _markdown_failures(result, plots, overview)
    lines += [
        plan.description,
        "",
        f"- plan: `{plan.path}`; plant `{plan.plant}` (`{plan.config.path}`); "
        f"controlled signal `{plan.signal}`",
        f"- controller: {mode.get('controller')}; "
        + (
            "simulated time"
            if mode.get("simulated_time")
            else f"real time on {mode.get('interface')} {mode.get('channel')}"
        ),
        f"- started {result.started_at}, {result.wall_s:.1f} s wall, {plan.duration_s:g} s plant time",
        f"- {loop_line(result.summary)}",
        f"- **{result.criteria_count()}**" + (f", {failed} failed" if failed else ""),
        "",
        '<a id="verdicts"></a>',
        "",
        "## Verdicts",
        "",
        "| " + " | ".join(VERDICT_HEADERS) + " |",
        "|" + "---|" * len(VERDICT_HEADERS),
    ]
    lines += ["| " + " | ".join(_md_cell(x) for x in _criterion_row(c)) + " |" for c in result.all_criteria]
    if overview:
        lines += [
            "",
            f'<a id="{step_anchor(None)}"></a>',
            "",
            "## The whole run",
            "",
            f'<a id="{plot_anchor(None)}"></a>',
            "",
            f"![whole run]({overview})",
        ]
    lines += ["", "## Steps", ""]
    for step in result.steps:
        lines += [
            f'<a id="{step_anchor(step.spec.index)}"></a>',
            "",
            f"### {step.spec.index + 1}. {step.spec.name} - {'pass' if step.passed else 'FAIL'}",
            "",
            f"{step.spec.describe_actions()}; t = {step.start_s:.3f} .. {step.end_s:.3f} s",
            "",
        ]
        if step.spec.description:
            lines += [step.spec.description, ""]
        missed = [c for c in step.criteria if c.failed]
        if missed:
            lines += ["Failed here:", "", *(f"- {_md_cell(failure_line(c))}" for c in missed), ""]
        if step.spec.index in plots:
            lines += [
                f'<a id="{plot_anchor(step.spec.index)}"></a>',
                "",
                f"![{step.spec.name}]({plots[step.spec.index]})",
                "",
            ]
    if result.fault_events:
        lines += [
            "## Fault events",
            "",
            "| t (s) | step | event | id | kind | target | reason |",
            "|---|---|---|---|---|---|---|",
        ]
        for e in result.fault_events:
            cells = [
                f"{float(e.get('t_s', 0.0)):.3f}",
                *(str(e.get(k, "")) for k in ("step", "event", "id", "kind", "target", "reason")),
            ]
            lines.append("| " + " | ".join(_md_cell(c) for c in cells) + " |")
    return "\n".join(lines) + "\n"


def _markdown_failures(result: PlanResult, plots: dict[int, str], overview: str | None) -> list[str]:
    """The failures first, one line each with links to the step and its plot (pytest's short test
    summary info); one line saying so when there are none."""
    failures = result.failures
    if not failures:
        return [f"**No failures: {result.criteria_count()}.**", ""]
    lines = [f"## Failures: {_failures_count(result)}", ""]
    for c in failures:
        links = [f"[{_section_name(c, overview)}](#{_section(c, overview)})"]
        if (c.step_index in plots) if c.step_index is not None else overview:
            links.append(f"[plot](#{plot_anchor(c.step_index)})")
        lines.append(f"- {_md_cell(failure_line(c))} ({', '.join(links)})")
    return [*lines, ""]


_CSS = """
body { font-family: system-ui, sans-serif; margin: 1.5em auto; max-width: 70em; color: #222; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: left; vertical-align: top; }
th { background: #f0f0f0; }
tr.fail td { background: #fde8e8; }
tr.pass td.verdict { color: #176b2c; font-weight: bold; }
tr.fail td.verdict { color: #a11; font-weight: bold; }
tr.na td { color: #666; } tr.na td.verdict { font-style: italic; }
p.symptom { background: #fff4e5; border-left: 0.3em solid #d9822b; padding: 0.4em 0.8em; }
div.step-body { display: flex; gap: 1em; align-items: flex-start; }
div.step-body img { flex: 0 0 auto; } ul.step-failures { font-size: 0.9em; }
.badge { display: inline-block; padding: 0.1em 0.6em; border-radius: 0.3em; color: #fff; }
.badge.pass { background: #2a8a43; } .badge.fail { background: #b3261e; }
img { max-width: 100%; border: 1px solid #ddd; }
ul.failures { border-left: 0.3em solid #b3261e; background: #fdf3f2; padding: 0.5em 0.5em 0.5em 2em; }
ul.failures li { margin: 0.2em 0; font-family: ui-monospace, monospace; font-size: 0.9em; }
p.no-failures { border-left: 0.3em solid #2a8a43; background: #f1f8f3; padding: 0.5em 1em; }
"""


def html_page(title: str, body: list[str]) -> str:
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f"<title>{html.escape(title)}</title>\n<style>{_CSS}</style>\n</head>\n<body>\n"
        + "\n".join(body)
        + "\n</body>\n</html>\n"
    )


def html_table(headers: Sequence[str], rows: Sequence[Sequence[str]], classes: Sequence[str] = ()) -> str:
    out = ["<table>", "<tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in headers) + "</tr>"]
    for k, row in enumerate(rows):
        css = f' class="{classes[k]}"' if k < len(classes) and classes[k] else ""
        cells = "".join(
            f'<td class="verdict">{html.escape(c)}</td>'
            if headers[j] == "verdict"
            else f"<td>{html.escape(c)}</td>"
            for j, c in enumerate(row)
        )
        out.append(f"<tr{css}>{cells}</tr>")
    out.append("</table>")
    return "\n".join(out)


def _failures_count(result: PlanResult) -> str:
    """``N of M criteria`` over the applicable ones, and how many were not applicable."""
    skipped = len(result.not_applicable)
    applicable = len(result.all_criteria) - skipped
    return f"{len(result.failures)} of {applicable} criteria" + (
        f" ({skipped} not applicable)" if skipped else ""
    )


def _html_symptoms(result: PlanResult) -> list[str]:
    """The symptom line (``hil_plant.acceptance.symptoms``), or nothing where none is found."""
    symptoms = symptom_line(result)
    if not symptoms:
        return []
    return [
        f'<p class="symptom" id="{SYMPTOM_ANCHOR}"><strong>What the response shows:</strong> '
        f"{html.escape(symptoms)}</p>"
    ]


def _html_failures(result: PlanResult, plots: dict[int, str], overview: str | None) -> list[str]:
    """``_markdown_failures`` as HTML: a list with links to each failing step and its plot."""
    failures = result.failures
    if not failures:
        return [f'<p class="no-failures" id="failures">No failures: {result.criteria_count()}.</p>']
    items = []
    for c in failures:
        links = [f'<a href="#{_section(c, overview)}">{_section_name(c, overview)}</a>']
        if (c.step_index in plots) if c.step_index is not None else overview:
            links.append(f'<a href="#{plot_anchor(c.step_index)}">plot</a>')
        items.append(f"<li>{html.escape(failure_line(c))} ({', '.join(links)})</li>")
    return [
        f'<h2 id="failures">Failures: {_failures_count(result)}</h2>',
        '<ul class="failures">',
        *items,
        "</ul>",
    ]


def render_html(result: PlanResult, plots: dict[int, str], overview: str | None) -> str:
    plan = result.plan
    verdict = "pass" if result.passed else "fail"
    mode = result.mode
    where = (
        "simulated time"
        if mode.get("simulated_time")
        else f"real time on {mode.get('interface')} {mode.get('channel')}"
    )
    body = [
        f"<h1>Acceptance: {html.escape(plan.name)} "
        f'<span class="badge {verdict}">{verdict.upper()}</span></h1>',
        *_html_symptoms(result),
        *_html_failures(result, plots, overview),
        f"<p>{html.escape(plan.description)}</p>",
        "<ul>",
        f"<li>plan <code>{html.escape(plan.path)}</code>, plant <code>{html.escape(plan.plant)}</code>, "
        f"signal <code>{html.escape(plan.signal)}</code></li>",
        f"<li>controller {html.escape(str(mode.get('controller')))}, {html.escape(where)}</li>",
        f"<li>started {html.escape(result.started_at)}, {result.wall_s:.1f} s wall, "
        f"{plan.duration_s:g} s plant time</li>",
        f"<li>{html.escape(loop_line(result.summary))}</li>",
        f"<li><strong>{html.escape(result.criteria_count())}</strong></li>",
        "</ul>",
        '<h2 id="verdicts">Verdicts</h2>',
        html_table(
            VERDICT_HEADERS,
            [_criterion_row(c) for c in result.all_criteria],
            ["na" if not c.applicable else "pass" if c.passed else "fail" for c in result.all_criteria],
        ),
    ]
    if overview:
        body += [
            f'<h2 id="{step_anchor(None)}">The whole run</h2>',
            f'<img id="{plot_anchor(None)}" src="{html.escape(overview)}" alt="whole run">',
        ]
    body.append("<h2>Steps</h2>")
    for step in result.steps:
        state = "pass" if step.passed else "fail"
        body.append(
            f'<h3 id="{step_anchor(step.spec.index)}">{step.spec.index + 1}. '
            f'{html.escape(step.spec.name)} <span class="badge {state}">{state}</span></h3>'
        )
        body.append(
            f"<p>{html.escape(step.spec.describe_actions())}; "
            f"t = {step.start_s:.3f} .. {step.end_s:.3f} s</p>"
        )
        if step.spec.description:
            body.append(f"<p>{html.escape(step.spec.description)}</p>")
        failed = [c for c in step.criteria if c.failed]
        listed = (
            '<ul class="step-failures">'
            + "".join(f"<li>{html.escape(failure_line(c))}</li>" for c in failed)
            + "</ul>"
            if failed
            else ""
        )
        if step.spec.index in plots:
            # a failing step's plot with its failures beside it: what failed next to what it looked like
            image = (
                f'<img id="{plot_anchor(step.spec.index)}" src="{html.escape(plots[step.spec.index])}" '
                f'alt="{html.escape(step.spec.name)}">'
            )
            body.append(f'<div class="step-body">{image}{listed}</div>' if listed else image)
        elif listed:
            body.append(listed)
    if result.fault_events:
        body.append("<h2>Fault events</h2>")
        rows = [
            [
                f"{float(e.get('t_s', 0.0)):.3f}",
                *(str(e.get(k, "")) for k in ("step", "event", "id", "kind", "target", "reason")),
            ]
            for e in result.fault_events
        ]
        body.append(html_table(("t (s)", "step", "event", "id", "kind", "target", "reason"), rows))
    return html_page(f"Acceptance: {plan.name}", body)


# ------------------------------------------------------------------------------------------------
# all of it


def write_plan_report(result: PlanResult, out_dir: str | Path, plots: bool = True) -> dict[str, Path]:
    """Write every file of the module docstring into ``out_dir``; their paths by name."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    plan = result.plan
    command = plan.config.model.input_names[0]
    step_plots: dict[int, str] = {}
    overview: str | None = None
    written: dict[str, Path] = {}
    if plots:
        # where each step begins, by its number, and where the last one ends
        boundaries = [(step.start_s, str(step.spec.index + 1)) for step in result.steps]
        if result.steps:
            boundaries.append((result.steps[-1].end_s, "end"))
        for step in result.steps:
            name = f"{PLOTS_DIR}/step_{step.spec.index + 1:02d}_{_slug(step.spec.name)}.png"
            lead = min(0.1, step.end_s - step.start_s)
            shown = [b for b in boundaries if step.start_s - lead - 1e-9 <= b[0] <= step.end_s + 1e-9]
            plot_window(
                result.trace, plan.signal, out / name,
                f"{step.spec.index + 1}. {step.spec.name} ({'pass' if step.passed else 'FAIL'})",
                step.start_s - lead, step.end_s, step_bands(step, result), command, shown,
            )  # fmt: skip
            step_plots[step.spec.index] = name
        overview = f"{PLOTS_DIR}/overview.png"
        end = result.steps[-1].end_s if result.steps else float(result.trace.time_s[-1])
        plot_window(
            result.trace, plan.signal, out / overview, f"{plan.name}: the whole run", 0.0, end,
            plan_bands(result, 0.0, end), command, boundaries,
        )  # fmt: skip
    written[JUNIT_XML] = out / JUNIT_XML
    written[JUNIT_XML].write_text(junit_document([plan_suite(result)]), encoding="utf-8")
    written[REPORT_MD] = out / REPORT_MD
    written[REPORT_MD].write_text(render_markdown(result, step_plots, overview), encoding="utf-8")
    written[REPORT_HTML] = out / REPORT_HTML
    written[REPORT_HTML].write_text(render_html(result, step_plots, overview), encoding="utf-8")
    data = result.as_dict()
    data["files"] = {
        "junit": JUNIT_XML,
        "markdown": REPORT_MD,
        "html": REPORT_HTML,
        "trace": TRACE_CSV,
        "plots": [step_plots[k] for k in sorted(step_plots)] + ([overview] if overview else []),
    }
    written[RESULTS_JSON] = out / RESULTS_JSON
    written[RESULTS_JSON].write_text(json.dumps(_json_safe(data), indent=2) + "\n", encoding="utf-8")
    written[TRACE_CSV] = out / TRACE_CSV
    result.trace.write_csv(written[TRACE_CSV])
    return written
