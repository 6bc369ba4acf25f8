"""The pytest plugin: the ``hil`` fixture as an acceptance test uses it, its options and marker,
the report it writes with ``--hil-report``, and that it costs the rest of a test suite nothing."""

from __future__ import annotations

import json
import math

import pytest

from hil_plant.acceptance.session import HilSession

pytest_plugins = ["pytester"]

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_speed_step(hil: HilSession) -> None:
    hil.setpoint(speed_rad_s=50).run(2.0)
    m = hil.metrics("speed_rad_s")
    assert m.overshoot_pct < 20 and m.rise_time_s < 0.15
    # the plant starts at its 3 mA operating point, 36 rad/s: a 14 rad/s step
    assert m.initial == pytest.approx(36.2, abs=0.5) and m.target == 50.0
    assert m.settling_time_s < 0.5 and abs(m.steady_state_error) < 0.1


def test_load_step_recovery(hil: HilSession) -> None:
    hil.setpoint(50).run(1.0)
    hil.load(load_resistance_Nsm5=6.0e10).run(1.0)
    d = hil.disturbance(band_pct=2)
    assert d.max_deviation > 2.0  # the load step is felt
    assert d.recovery_time_s < 0.4
    trace = hil.trace
    assert trace["load_resistance_Nsm5"][-1] == pytest.approx(6.0e10)
    assert float(trace["p_pump_bar"][-1]) > 40.0


@pytest.mark.hil(config="cylinder")
def test_cylinder_position_step(hil: HilSession) -> None:
    hil.setpoint(position_mm=100).run(0.3)
    hil.setpoint(position_mm=120).run(1.0)
    m = hil.metrics()
    assert hil.plant == "cylinder" and hil.signal == "position_mm"
    assert m.rise_time_s < 0.15 and m.overshoot_pct < 5


def test_ramp_and_square_setpoints(hil: HilSession) -> None:
    hil.setpoint(50).run(0.8)
    hil.ramp(to=70, over_s=0.5).run(0.8)
    trace = hil.trace
    assert trace["setpoint"][-1] == pytest.approx(70.0, abs=0.02)
    assert trace["speed_rad_s"][-1] == pytest.approx(70.0, abs=0.5)
    hil.square(low=60, high=80, period_s=0.4).run(0.8)
    sent = [v for t, v in hil.bench.setpoint_log if t >= 1.6]
    assert {round(v) for v in sent} == {60, 80}


def test_wrong_setpoint_name_is_a_type_error(hil: HilSession) -> None:
    with pytest.raises(TypeError, match="position_mm"):
        hil.setpoint(position_mm=10)
    with pytest.raises(TypeError, match="not a load of plant hst"):
        hil.load(load_mass_kg=3)


INNER_TESTS = """
import pytest

def test_good_step(hil):
    hil.setpoint(speed_rad_s=50).run(1.0).setpoint(speed_rad_s=70).run(0.8)
    m = hil.metrics()
    assert m.overshoot_pct < 20 and m.rise_time_s < 0.15

def test_not_hil():
    assert True
"""


def test_report_beside_pytest_output(pytester: pytest.Pytester) -> None:
    pytester.makepyfile(test_inner=INNER_TESTS)
    report = pytester.path / "hil_report"
    bad = "hil_plant.acceptance.testing_controllers:HighGainController"
    result = pytester.runpytest("--hil-report", str(report), "--hil-controller", bad, "--junitxml=junit.xml")
    result.assert_outcomes(passed=1, failed=1)
    results = json.loads((report / "results.json").read_text())
    (case,) = results["tests"]  # only the test that used the fixture
    assert case["test"].endswith("test_good_step") and case["outcome"] == "failed"
    assert case["mode"] == "simulated time"
    assert [m["kind"] for m in case["metrics"]] == ["step response"]
    assert (report / case["plot"]).read_bytes()[:8] == PNG_MAGIC
    html = (report / "report.html").read_text()
    assert "0 of 1 tests passed" in html and case["plot"] in html
    assert "test_good_step - failed" in (report / "report.md").read_text()
    assert (pytester.path / "junit.xml").exists()


def test_options_reach_the_fixture(pytester: pytest.Pytester) -> None:
    pytester.makepyfile(
        test_inner="""
def test_options(hil):
    assert hil.plant == "cylinder"
    assert type(hil.controller).__name__ == "NoAntiWindupController"
    assert hil.simulated_time and hil.interface == "virtual"
    assert hil.settings.rx_timeout_cycles == 7
"""
    )
    result = pytester.runpytest(
        "--hil-config", "cylinder",
        "--hil-controller", "hil_plant.acceptance.testing_controllers:NoAntiWindupController",
        "--hil-rx-timeout-cycles", "7",
    )  # fmt: skip
    result.assert_outcomes(passed=1)


def test_an_external_controller_needs_real_time(pytester: pytest.Pytester) -> None:
    pytester.makepyfile(test_inner="def test_x(hil):\n    pass\n")
    result = pytester.runpytest("--hil-controller", "external")
    result.assert_outcomes(errors=1)
    result.stdout.fnmatch_lines(["*simulated time needs an in-process controller*"])


def test_the_plugin_imports_nothing_until_the_fixture_is_used(pytester: pytest.Pytester) -> None:
    pytester.makepyfile(
        test_inner="""
import sys

def test_lazy():
    assert "hil_plant.acceptance.pytest_plugin" in sys.modules
    plugin = "hil_plant.acceptance.pytest_plugin"
    loaded = [m for m in sys.modules if m.startswith("hil_plant.") and m != plugin]
    assert loaded == ["hil_plant.acceptance"], loaded
    assert "numpy" not in sys.modules and "can" not in sys.modules
"""
    )
    result = pytester.runpytest_subprocess("-p", "no:cacheprovider")
    result.assert_outcomes(passed=1)


def test_metrics_are_logged_for_the_report(hil: HilSession) -> None:
    hil.setpoint(50).run(0.5)
    hil.metrics(band_pct=5)
    (entry,) = hil.metrics_log
    assert entry["kind"] == "step response" and entry["signal"] == "speed_rad_s"
    assert math.isfinite(entry["values"]["rise_time_s"]) and entry["values"]["band_pct"] == 5.0
