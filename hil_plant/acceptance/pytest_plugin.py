"""pytest plugin: the ``hil`` fixture, so that acceptance tests are plain pytest functions.

Installed with hil_plant (entry point ``pytest11``)::

    def test_speed_step(hil):
        hil.setpoint(speed_rad_s=50).run(2.0)
        m = hil.metrics("speed_rad_s")
        assert m.overshoot_pct < 20 and m.rise_time_s < 0.15

``hil`` is a fresh ``hil_plant.acceptance.session.HilSession`` per test: ``setpoint``, ``ramp``,
``square``, ``load``, ``faults`` and ``run`` drive it; ``metrics`` (a step response),
``disturbance`` (a recovery) and ``trace`` (every recorded signal) read it. Options:

=============================  ===================================================================
``--hil-config CFG``           plant config, or ``hst`` / ``cylinder`` (default: hst)
``--hil-controller M:O``       in-process controller (default ``reference``); ``external`` for a
                               controller on the bus (needs ``--hil-realtime`` and a real bus)
``--hil-realtime``             wall clock instead of simulated time
``--hil-interface I``          python-can interface (default virtual; real time only otherwise)
``--hil-channel C``            bus channel (default per interface)
``--hil-rx-timeout-cycles N``  the plant's RX timeout, in command cycles
``--hil-report DIR``           write DIR/report.md, DIR/report.html (a plot per test) and
                               DIR/results.json beside pytest's own output (``--junitxml``)
=============================  ===================================================================

A test can choose its own plant: ``@pytest.mark.hil(config="cylinder")`` (also ``controller``,
``signal``). Only tests that ask for ``hil`` pay for it: this module imports nothing of hil_plant
until the fixture is used, so loading the plugin costs the rest of a test suite nothing.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Generator, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pytest

if TYPE_CHECKING:
    from hil_plant.acceptance.session import HilSession

__all__ = ["hil"]

_REPORTS = pytest.StashKey["HilReport"]()
_CALL_REPORT = pytest.StashKey[pytest.TestReport]()


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("hil", "hil_plant acceptance tests (the hil fixture)")
    group.addoption(
        "--hil-config", default=None, help="plant config or plant name for the hil fixture (default hst)"
    )
    group.addoption(
        "--hil-controller",
        default=None,
        help="in-process controller module:object (default: reference); 'external' for one on the bus",
    )
    group.addoption(
        "--hil-realtime", action="store_true", default=False, help="run the hil fixture on the wall clock"
    )
    group.addoption(
        "--hil-interface", default=None, help="python-can interface for the hil fixture (default virtual)"
    )
    group.addoption("--hil-channel", default=None, help="bus channel for the hil fixture")
    group.addoption(
        "--hil-rx-timeout-cycles", type=int, default=None, help="the plant's RX timeout in cycles"
    )
    group.addoption("--hil-report", default=None, metavar="DIR", help="write the hil tests' report into DIR")


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers", "hil(config=None, controller=None, signal=None): options of the hil fixture for this test"
    )
    report_dir = config.getoption("--hil-report", default=None)
    if report_dir:
        config.stash[_REPORTS] = HilReport(Path(report_dir))


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(
    item: pytest.Item, call: pytest.CallInfo[None]
) -> Generator[None, pytest.TestReport, pytest.TestReport]:
    report = yield
    # Only the hil tests' outcomes are kept, for their section of the report.
    if report.when == "call" and "hil" in getattr(item, "fixturenames", ()):
        item.stash[_CALL_REPORT] = report
    return report


@dataclass
class HilCase:
    nodeid: str
    outcome: str
    plant: str
    signal: str
    mode: str
    wall_s: float
    metrics: list[dict[str, Any]]
    trace: Any
    message: str = ""


@dataclass
class HilReport:
    """The hil tests of one pytest session, written at its end."""

    folder: Path
    cases: list[HilCase] = field(default_factory=list)

    def write(self) -> None:
        from hil_plant.acceptance.report import html_page, html_table, plot_window

        self.folder.mkdir(parents=True, exist_ok=True)
        md = ["# hil_plant acceptance tests", ""]
        passed = sum(1 for c in self.cases if c.outcome == "passed")
        md += [
            f"{passed} of {len(self.cases)} tests passed.",
            "",
            "| test | outcome | plant | mode | wall (s) |",
        ]
        md += ["|---|---|---|---|---|"]
        md += [f"| `{c.nodeid}` | {c.outcome} | {c.plant} | {c.mode} | {c.wall_s:.2f} |" for c in self.cases]
        body = [
            "<h1>hil_plant acceptance tests</h1>",
            f"<p>{passed} of {len(self.cases)} tests passed.</p>",
            html_table(
                ("test", "verdict", "plant", "mode", "wall (s)"),
                [(c.nodeid, c.outcome, c.plant, c.mode, f"{c.wall_s:.2f}") for c in self.cases],
                ["pass" if c.outcome == "passed" else "fail" for c in self.cases],
            ),
        ]
        results = []
        for index, case in enumerate(self.cases):
            image = f"plots/test_{index + 1:02d}.png"
            trace = case.trace
            has_rows = trace is not None and len(trace) > 0
            if has_rows:
                end = float(trace.time_s[-1])
                plot_window(trace, case.signal, self.folder / image, case.nodeid, 0.0, end, (), None)
            rows = [
                (m["kind"], m["signal"], ", ".join(f"{k} {_fmt(v)}" for k, v in m["values"].items()))
                for m in case.metrics
            ]
            md += ["", f"## {case.nodeid} - {case.outcome}", ""]
            if case.message:
                md += ["```", case.message, "```", ""]
            if rows:
                md += ["| metrics | signal | values |", "|---|---|---|"] + [
                    f"| {a} | {b} | {c} |" for a, b, c in rows
                ]
            if has_rows:
                md += ["", f"![{case.nodeid}]({image})"]
            body.append(f"<h2>{_escape(case.nodeid)} - {case.outcome}</h2>")
            if case.message:
                body.append(f"<pre>{_escape(case.message)}</pre>")
            if rows:
                body.append(html_table(("metrics", "signal", "values"), rows))
            if has_rows:
                body.append(f'<img src="{image}" alt="{_escape(case.nodeid)}">')
            results.append(
                {
                    "test": case.nodeid,
                    "outcome": case.outcome,
                    "plant": case.plant,
                    "mode": case.mode,
                    "wall_s": round(case.wall_s, 3),
                    "metrics": case.metrics,
                    "plot": image if has_rows else None,
                }
            )
        (self.folder / "report.md").write_text("\n".join(md) + "\n", encoding="utf-8")
        (self.folder / "report.html").write_text(
            html_page("hil_plant acceptance tests", body), encoding="utf-8"
        )
        (self.folder / "results.json").write_text(
            json.dumps({"tests": results}, indent=2) + "\n", encoding="utf-8"
        )


def _escape(text: str) -> str:
    import html

    return html.escape(text)


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}" if math.isfinite(value) else "undefined"
    return str(value)


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    report = session.config.stash.get(_REPORTS, None)
    if report is not None and report.cases:
        report.write()


def _options(request: pytest.FixtureRequest) -> dict[str, Any]:
    config = request.config
    marker = request.node.get_closest_marker("hil")
    marked: dict[str, Any] = dict(marker.kwargs) if marker is not None else {}
    realtime = bool(config.getoption("--hil-realtime"))
    controller = marked.get("controller", config.getoption("--hil-controller")) or "reference"
    if controller == "external":
        controller = None
    return {
        "config": marked.get("config", config.getoption("--hil-config")) or "hst",
        "controller": controller,
        "simulated_time": not realtime,
        "interface": config.getoption("--hil-interface") or "virtual",
        "channel": config.getoption("--hil-channel"),
        "signal": marked.get("signal"),
        "rx_timeout_cycles": config.getoption("--hil-rx-timeout-cycles"),
    }


@pytest.fixture
def hil(request: pytest.FixtureRequest) -> Iterator[HilSession]:
    """A plant, a controller under test and a test bench, ready to be driven (module docstring)."""
    from hil_plant.acceptance.session import HilSession

    options = _options(request)
    began = time.monotonic()
    session = HilSession(**options)
    try:
        yield session
    finally:
        session.close()
        report = request.config.stash.get(_REPORTS, None)
        if report is not None:
            call: pytest.TestReport | None = request.node.stash.get(_CALL_REPORT, None)
            outcome = call.outcome if call is not None else "error"
            message = str(call.longrepr)[-2000:] if call is not None and call.failed else ""
            mode = (
                "simulated time"
                if session.simulated_time
                else f"real time on {session.interface} {session.channel}"
            )
            report.cases.append(
                HilCase(
                    request.node.nodeid, outcome, session.plant, session.signal, mode,
                    time.monotonic() - began, list(session.metrics_log), session.trace, message,
                )
            )  # fmt: skip
