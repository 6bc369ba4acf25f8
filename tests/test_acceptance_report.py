"""``hil-plant accept --report DIR``: the JUnit file validates against the Ant JUnit schema, the
HTML report parses and its plots exist, results.json and trace.csv hold the run, the progress bar
shows the steps, and the exit status is the verdict."""

from __future__ import annotations

import csv
import io
import json
import math
import re
from html.parser import HTMLParser
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from hil_plant.cli import main
from hil_plant.config import config_dir
from hil_plant.progress import ProgressBar

PLANS = config_dir() / "acceptance"
SCHEMA = Path(__file__).parent / "files" / "junit_ant.xsd"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
SMALL_PLAN: dict[str, Any] = {
    "name": "small",
    "description": "a speed step and a load step",
    "config": "hst",
    "initial": {"setpoint": 50.0, "load_resistance_Nsm5": 7.5e9},
    "settle_s": 0.5,
    "criteria": {"no_rx_timeout": True},
    "steps": [
        {
            "name": "step to 70",
            "duration_s": 0.6,
            "setpoint": 70.0,
            "criteria": {"rise_time_s": 0.12, "overshoot_pct": 5.0, "settling_time_s": {"max": 0.35}},
        },
        {
            "name": "Rpl up",
            "duration_s": 0.6,
            "load": {"load_resistance_Nsm5": 2.0e10},
            "criteria": {"recovery_time_s": {"max": 0.4, "band_pct": 2}, "peak_pressure_bar": 98.0},
        },
    ],
}


class _Page(HTMLParser):
    """Images, table rows and headings of a page."""

    def __init__(self) -> None:
        super().__init__()
        self.images: list[str] = []
        self.rows = 0
        self.headings: list[str] = []
        self._in_heading = False

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        if tag == "img":
            self.images.append(dict(attrs).get("src") or "")
        elif tag == "tr":
            self.rows += 1
        elif tag in ("h1", "h2", "h3"):
            self._in_heading = True
            self.headings.append("")

    def handle_endtag(self, tag: str) -> None:
        if tag in ("h1", "h2", "h3"):
            self._in_heading = False

    def handle_data(self, data: str) -> None:
        if self._in_heading:
            self.headings[-1] += data


def validate_junit(path: Path) -> Any:
    xmlschema = pytest.importorskip("xmlschema", reason="the test extra installs xmlschema")
    schema = xmlschema.XMLSchema(str(SCHEMA))
    schema.validate(str(path))
    return schema.to_dict(str(path))


@pytest.fixture(scope="module")
def fault_report(tmp_path_factory: pytest.TempPathFactory) -> Path:
    pytest.importorskip("hil_plant.faults.script", reason="the fault plan needs hil_plant.faults")
    out = tmp_path_factory.mktemp("report")
    assert (
        main(["accept", str(PLANS / "hst_faults.yaml"), "--controller", "reference", "--report", str(out)])
        == 0
    )
    return out


def test_junit_validates_and_has_one_case_per_criterion(fault_report: Path) -> None:
    document = validate_junit(fault_report / "junit.xml")
    results = json.loads((fault_report / "results.json").read_text())
    (suite,) = document["testsuite"]
    assert suite["@name"] == "hst_faults"
    assert int(suite["@tests"]) == results["criteria_total"] == len(suite["testcase"])
    assert int(suite["@failures"]) == 0
    names = {case["@name"] for case in suite["testcase"]}
    assert "time_to_safe_state_s <= 0.01 s" in names


def test_the_schema_rejects_what_ci_readers_would_reject() -> None:
    xmlschema = pytest.importorskip("xmlschema")
    schema = xmlschema.XMLSchema(str(SCHEMA))
    assert not schema.is_valid("<testsuites><testsuite name='x'/></testsuites>")
    suite = (
        "<testsuite name='x' timestamp='{stamp}' hostname='h' tests='0' failures='0' errors='0' time='0'>"
        "<properties/><system-out/><system-err/></testsuite>"
    )
    assert not schema.is_valid(suite.format(stamp="2024-01-01T00:00:00Z"))  # no time zone in Ant's format
    assert schema.is_valid(suite.format(stamp="2024-01-01T00:00:00"))


def test_html_report_renders_with_its_plots(fault_report: Path) -> None:
    page = _Page()
    page.feed((fault_report / "report.html").read_text(encoding="utf-8"))
    page.close()
    results = json.loads((fault_report / "results.json").read_text())
    assert page.headings[0].startswith("Acceptance: hst_faults") and "PASS" in page.headings[0]
    # the verdict table: a header row and one row per criterion (the fault events table follows)
    assert page.rows >= results["criteria_total"] + 1
    assert len(page.images) == len(results["steps"]) + 1  # a plot per step and the whole run
    for src in page.images:
        image = fault_report / src
        assert image.read_bytes()[:8] == PNG_MAGIC, src
        assert image.stat().st_size > 10_000  # a drawn figure, not an empty canvas
    assert set(results["files"]["plots"]) == set(page.images)


def test_markdown_results_and_trace(fault_report: Path) -> None:
    markdown = (fault_report / "report.md").read_text()
    results = json.loads((fault_report / "results.json").read_text())
    total = results["criteria_total"]
    # the answer first: right under the title, before the plan's description
    assert markdown.startswith(
        f"# Acceptance: hst_faults - PASS\n\n**No failures: {total} of {total} criteria passed.**\n"
    )
    assert "| step | criterion | watches | limit | value | verdict | note |" in markdown
    # the plan narrows its pressure limit to the supply side: the row says so, and what it leaves out
    (limit,) = [c for c in results["plan_criteria"] if c["criterion"] == "pressure_limit_bar"]
    assert limit["signals"] == ["p_motor_in_bar", "p_pump_bar"]
    assert limit["unwatched"] == ["p_motor_out_bar"]
    # and what the unwatched pressure did: its peak, said but not judged
    assert re.search(r"; not watched, peak p_motor_out_bar [0-9]+\.[0-9] bar$", limit["detail"]), limit
    assert (
        "| plan | pressure_limit_bar | p_motor_in_bar, p_pump_bar; not p_motor_out_bar "
        "| no pressure over 110 bar |"
    ) in markdown
    safe = next(c for c in results["steps"][0]["criteria"] if c["criterion"] == "time_to_safe_state_s")
    assert safe["signals"] == ["plant_state"]
    for line in markdown.splitlines():
        if line.startswith("!["):
            assert (fault_report / line.split("(")[-1].rstrip(")")).exists()
    text = (fault_report / "results.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    assert results["verdict"] == "pass" and results["mode"]["simulated_time"] is True
    assert {e["event"] for e in results["fault_events"]} >= {"start", "end"}
    assert results["loop"]["supervision"]["safe_entries"] >= 1
    with open(fault_report / "trace.csv", newline="") as handle:
        reader = csv.reader(handle)
        header = next(reader)
        rows = sum(1 for _ in reader)
    assert {"time_s", "setpoint", "speed_rad_s", "valve_current_mA", "plant_state", "rx_timeout"} <= set(
        header
    )
    plant_time_s = results["steps"][-1]["end_s"]
    assert rows == pytest.approx(plant_time_s / 1e-3, abs=2)


def test_a_failing_controller_exits_1_with_junit_failures(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plan = tmp_path / "small.yaml"
    plan.write_text(yaml.safe_dump(SMALL_PLAN))
    out = tmp_path / "report"
    bad = "hil_plant.acceptance.testing_controllers:HighGainController"
    assert main(["accept", str(plan), "--controller", bad, "--report", str(out), "--no-plots"]) == 1
    captured = capsys.readouterr()
    assert captured.out.strip().splitlines()[-1].startswith("small: FAIL: ")
    assert "[" in captured.err  # the progress bar
    document = validate_junit(out / "junit.xml")
    (suite,) = document["testsuite"]
    failures = [case for case in suite["testcase"] if "failure" in case]
    assert int(suite["@failures"]) == len(failures) > 0
    assert all(case["failure"]["@message"] for case in failures)
    # a CI reader sees what each failing criterion watched
    assert all(case["failure"]["$"].splitlines()[-1].startswith("watches ") for case in failures)
    results = json.loads((out / "results.json").read_text())
    assert results["verdict"] == "fail" and results["criteria_failed"] == len(failures)
    assert not (out / "plots").exists()
    # the report leads with the symptom the high-gain loop shows (a limit cycle), then one line per
    # failure, in the order of the verdict table, each linking to its step's section (no plot
    # links without plots)
    markdown = (out / "report.md").read_text()
    head = markdown.split("\n\n")
    assert head[0] == "# Acceptance: small - FAIL"
    assert head[1] == '<a id="symptoms"></a>'
    assert re.fullmatch(
        r"\*\*What the response shows:\*\* speed_rad_s oscillates at [0-9.-]+ Hz, \+-[0-9.-]+ rad/s about "
        r"the setpoint \(a limit cycle\) in steps? [0-9, ]+(; .*)?\.",
        head[2],
    ), head[2]
    skipped = results["criteria_not_applicable"]
    counted = f"{len(failures)} of {results['criteria_total'] - skipped} criteria"
    assert head[3] == f"## Failures: {counted}" + (f" ({skipped} not applicable)" if skipped else "")
    lines = head[4].splitlines()
    failed = [c for s in results["steps"] for c in s["criteria"] if c["verdict"] == "fail"]
    assert len(lines) == len(failed)
    for line, criterion in zip(lines, failed, strict=True):
        where = f"{criterion['step'] + 1}. {criterion['step_name']}"
        assert line.startswith(f"- FAILED {where} :: {criterion['criterion']} - measured "), line
        assert f"limit: {criterion['limit_text']} (watches " in line
        anchor = f"step-{criterion['step'] + 1}"
        assert line.endswith(f"([step](#{anchor}))") and f'<a id="{anchor}"></a>' in markdown
        assert "[plot]" not in line


def test_accept_json_prints_the_result_as_one_line_the_same_as_results_json(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plan = tmp_path / "small.yaml"
    plan.write_text(yaml.safe_dump({**SMALL_PLAN, "steps": [SMALL_PLAN["steps"][0]]}))
    out = tmp_path / "report"
    bad = "hil_plant.acceptance.testing_controllers:HighGainController"
    argv = ["accept", str(plan), "--controller", bad, "--report", str(out), "--no-plots", "--json"]
    assert main(argv) == 1
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 1  # no verdict table, no human line: a program reads stdout
    printed = json.loads(lines[0])
    written = json.loads((out / "results.json").read_text())
    assert printed.pop("report") == str(out)
    written.pop("files")
    assert printed == written
    assert printed["verdict"] == "fail" and printed["criteria_failed"] > 0


def test_a_plan_wide_pressure_limit_watches_every_pressure_of_the_rig(tmp_path: Path) -> None:
    plan = tmp_path / "small.yaml"
    plan.write_text(
        yaml.safe_dump(
            {
                **SMALL_PLAN,
                "criteria": {"pressure_limit_bar": {"max": 99.0}},
                "steps": [SMALL_PLAN["steps"][0]],
            }
        )
    )
    out = tmp_path / "report"
    bad = "hil_plant.acceptance.testing_controllers:HighGainController"
    assert (
        main(["accept", str(plan), "--controller", bad, "--report", str(out), "--no-plots", "--quiet"]) == 1
    )
    results = json.loads((out / "results.json").read_text())
    (limit,) = results["plan_criteria"]
    # the high gain pumps the motor outlet (the return side) over the limit: watched, and caught
    assert limit["signals"] == ["p_motor_in_bar", "p_motor_out_bar", "p_pump_bar"]
    assert limit["unwatched"] == [] and not limit["passed"]
    assert "(p_motor_out_bar)" in limit["detail"]
    # its failure line links to the verdict table (no plots: no whole-run section)
    markdown = (out / "report.md").read_text()
    (line,) = [line for line in markdown.splitlines() if line.startswith("- FAILED plan :: ")]
    assert line.endswith("([verdicts](#verdicts))") and '<a id="verdicts"></a>' in markdown
    assert 'href="#verdicts"' in (out / "report.html").read_text()
    trace = (out / "trace.csv").read_text().splitlines()
    header = trace[0].split(",")
    column = header.index("p_motor_out_bar")
    assert max(float(row.split(",")[column]) for row in trace[1:]) > 99.0


def test_every_trace_of_a_plot_has_a_legend_entry_and_a_colour_of_its_own() -> None:
    from matplotlib.colors import to_hex

    from hil_plant.acceptance.report import Band, window_figure
    from hil_plant.acceptance.session import Trace

    t = np.arange(0.0, 1.0, 1e-3)
    columns = {
        "time_s": t,
        "frame_time_s": t,
        "setpoint": np.where(t < 0.5, 50.0, 70.0),
        "speed_rad_s": 50.0 + 20.0 * (t > 0.5),
        "p_motor_in_bar": 60.0 + 0 * t,
        "p_motor_out_bar": 5.0 + 0 * t,
        "p_pump_bar": 30.0 + 0 * t,
        "valve_current_mA": 4.0 + 0 * t,
        "plant_state": np.where(t < 0.7, 1.0, 3.0),
    }
    bands = [Band("hline", "limit 99 bar", 0.0, 1.0, 99.0, axis="pressure")]
    figure = window_figure(
        Trace(columns), "speed_rad_s", "x", 0.0, 1.0, bands, "valve_current_mA", [(0.5, "1"), (1.0, "end")]
    )
    traces: dict[str, str] = {}
    legend_texts: set[str] = set()
    for ax in figure.axes:
        legend = ax.get_legend()
        if legend is not None:
            legend_texts |= {text.get_text() for text in legend.get_texts()}
        for line in ax.get_lines():
            if np.size(line.get_xdata()) == t.size:  # a recorded trace, not a limit or a boundary
                traces[str(line.get_label())] = to_hex(line.get_color())
    expected = {
        "setpoint (sent)", "speed_rad_s", "p_motor_in_bar", "p_motor_out_bar", "p_pump_bar",
        "valve_current_mA", "plant state (right axis)",
    }  # fmt: skip
    assert set(traces) == expected
    assert expected | {"step boundary", "limit 99 bar"} <= legend_texts
    assert len(set(traces.values())) == len(traces), traces
    # the step boundaries run through all three panels
    panels = figure.axes[:3]
    for ax in panels:
        vertical = [
            line
            for line in ax.get_lines()
            if np.asarray(line.get_xdata(), dtype=float).tolist() in ([0.5, 0.5], [1.0, 1.0])
        ]
        assert len(vertical) == 2


def test_the_reference_passes_the_small_plan_quietly(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plan = tmp_path / "small.yaml"
    plan.write_text(yaml.safe_dump(SMALL_PLAN))
    assert main(["accept", str(plan), "--controller", "reference", "--quiet"]) == 0
    captured = capsys.readouterr()
    assert captured.out == "small: PASS: 6 of 6 criteria passed\n"
    assert captured.err == ""


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_bar_on_a_terminal_and_in_a_log() -> None:
    log = io.StringIO()
    bar = ProgressBar(log, total=4, width=8)
    bar(0, "settle", 0.0)
    bar(2, "step three", 1.5)
    bar.close()
    lines = log.getvalue().splitlines()
    assert lines[0].startswith("[--------]  0/4  settle")
    assert lines[1].startswith("[####----]  2/4  step three") and lines[1].endswith("1.5 s")
    tty = _Tty()
    bar = ProgressBar(tty, total=2, width=4)
    bar(1, "a rather long step name", 0.2)
    bar(2, "end", 0.4)
    bar.close()
    text = tty.getvalue()
    assert text.count("\r") == 2 and text.endswith("\n") and "\n" not in text[:-1]
    assert math.isclose(bar.min_interval_s, 0.1)


def test_log_keeps_the_plant_loops_frames_and_signals(tmp_path: Path) -> None:
    plan = tmp_path / "small.yaml"
    plan.write_text(yaml.safe_dump(SMALL_PLAN))
    log = tmp_path / "log"
    assert main(["accept", str(plan), "--controller", "reference", "--quiet", "--log", str(log)]) == 0
    frames = (log / "frames.log").read_text().splitlines()
    # the controller's valve commands (0x100) and the bench's load setpoints (0x210) in the log
    assert any(" 100#" in line for line in frames) and any(" 210#" in line for line in frames)
    summary = json.loads((log / "summary.json").read_text())
    assert summary["plant"] == "hst" and summary["state"] == "Running"
    with open(log / "signals.csv", newline="") as handle:
        assert sum(1 for _ in handle) > 1000
