"""The rig ``mts_press`` as a full rig: simulate, run over CAN against the reference controller (an
outer PI on the press's own displacement loop), accept its plan, a fault script; ``diagnose`` is
tests/test_gap_real.py's."""

from __future__ import annotations

import csv
import itertools
import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from hil_plant.bus.plant_maps import default_signal_map
from hil_plant.cli import main
from hil_plant.config import config_dir, load_config, resolve_config
from hil_plant.rigs import get_rig
from hil_plant.rigs.mts_press.equations import PressParams

ROOT = Path(__file__).resolve().parent.parent
PLAN = config_dir() / "acceptance" / "mts_press_displacement.yaml"
FAULTS = config_dir() / "faults"
_channels = itertools.count()


def columns(path: Path) -> dict[str, np.ndarray]:
    with open(path, encoding="utf-8", newline="") as handle:
        rows = list(csv.reader(handle))
    body = np.array(rows[1:], dtype=float)
    return {name: body[:, i] for i, name in enumerate(rows[0])}


def params() -> PressParams:
    value = load_config(resolve_config("mts_press")).params
    assert isinstance(value, PressParams)
    return value


def run(tmp_path: Path, *args: str) -> tuple[dict, dict[str, np.ndarray]]:
    """``hil-plant run mts_press`` on a private virtual channel in simulated time, logged."""
    channel = f"hil_plant_mts_{os.getpid()}_{next(_channels)}"
    argv = ["run", "mts_press", "--channel", channel, "--simulated-time", "--log", str(tmp_path), *args]
    assert main(argv) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    return summary, columns(tmp_path / "signals.csv")


def test_the_rig_declares_a_bus_a_reference_loop_and_its_fault_targets(
    capsys: pytest.CaptureFixture[str],
) -> None:
    rig = get_rig("mts_press")
    signal_map = default_signal_map("mts_press")
    assert signal_map.signals["position_cmd_mm"].message_name == "MtsPositionCmd"
    assert {"position_mm", "force_N", "plant_state"} <= set(signal_map.names("readings"))
    assert rig.reference_loop is not None
    assert rig.reference_loop.command_name == "position_cmd_mm"
    assert rig.setpoint_of("position_mm") == "position_setpoint_mm"
    assert set(rig.fault_targets["supply_drop"]) == {"loop_gain_1_s"}
    assert main(["rigs", "mts_press", "--json"]) == 0
    (info,) = json.loads(capsys.readouterr().out)["rigs"]
    assert info["bus"] and info["reference_loop"]["measurement"] == "position_mm"


def test_simulate_follows_the_press_loop_in_closed_form(tmp_path: Path) -> None:
    out = tmp_path / "step.csv"
    scenario = config_dir() / "scenarios" / "mts_press_displacement_step.yaml"
    assert main(["simulate", "mts_press", "--scenario", str(scenario), "--out", str(out)]) == 0
    data = columns(out)
    p = params()
    # tau x'' + x' = K (g r - x), a linear second-order loop: its two real poles
    disc = math.sqrt(1.0 - 4.0 * p.loop_gain_1_s * p.loop_lag_s)
    slow, fast = (1.0 - disc) / (2.0 * p.loop_lag_s), (1.0 + disc) / (2.0 * p.loop_lag_s)
    after = data["time_s"] - 0.2
    moving = after > 0.0
    t = after[moving]
    x_m = (
        p.command_gain
        * 1.0e-3
        * (1.0 - (fast * np.exp(-slow * t) - slow * np.exp(-fast * t)) / (fast - slow))
    )
    expected_mm = x_m * 1.0e3 + p.position_offset_mm
    np.testing.assert_allclose(data["position_mm"][moving], expected_mm, atol=2e-4)
    assert np.all(data["position_mm"][~moving] == pytest.approx(p.position_offset_mm))
    # the load cell: F = c v + k x + f0, at rest at the end
    assert data["force_N"][-1] == pytest.approx(p.stiffness_N_m * x_m[-1] + p.preload_N, abs=0.05)


def test_run_on_the_virtual_bus_against_the_reference_controller(tmp_path: Path) -> None:
    summary, data = run(tmp_path, "--duration", "0.6", "--setpoint", "1.0")
    p = params()
    position, command, t = data["position_mm"], data["position_cmd_mm"], data["time_s"]
    start = position[0]
    assert start == pytest.approx(p.position_offset_mm)  # the press at rest at its zero
    span = 1.0 - start
    assert (position.max() - 1.0) / span < 0.005  # no overshoot to speak of
    outside = np.nonzero(np.abs(position - 1.0) > 0.02 * span)[0]
    assert t[outside[-1]] < 0.12  # within 2 % after 0.1 s
    t90 = t[np.argmax(position >= start + 0.9 * span)]
    assert 0.03 < t90 < 0.07
    # the outer PI removes the press's offset and command scale: on the setpoint to the DBC's LSB
    assert position[-1] == pytest.approx(1.0, abs=2e-3)
    assert command[-1] == pytest.approx((1.0 - p.position_offset_mm) / p.command_gain, abs=2e-3)
    assert summary["supervision"]["rx_timeouts"] == 0
    assert summary["bus"]["codec"]["rejected"] == 0
    assert summary["bus"]["supervised_messages"] == ["MtsPositionCmd"]
    (peer,) = summary["peers"]
    assert peer["measurement_name"] == "position_mm" and peer["frames_accepted"] > 500


def test_a_command_gain_loss_is_taken_up_by_the_outer_loop(tmp_path: Path) -> None:
    script = FAULTS / "mts_press_command_gain_loss.yaml"
    summary, data = run(tmp_path, "--duration", "1.0", "--faults", str(script))
    assert [event["event"] for event in summary["fault_events"]] == ["start", "active"]
    position, command, t = data["position_mm"], data["position_cmd_mm"], data["time_s"]
    before = int(np.searchsorted(t, 0.5))
    assert position[before - 1] == pytest.approx(1.0, abs=2e-3)
    # the press runs towards 70 % of the command until the integral has made up for it
    dip = position[before:].min()
    assert 0.75 < dip < 0.95
    back = t[before:][np.abs(position[before:] - 1.0) > 0.02][-1]
    assert back - 0.5 < 0.2
    assert position[-1] == pytest.approx(1.0, abs=2e-3)
    # the command that reaches the press is what it was before; the controller sends 1/0.7 of it
    assert command[-1] == pytest.approx(command[before - 1], abs=2e-3)


def test_the_plan_passes_with_the_reference_controller(tmp_path: Path) -> None:
    assert main(["accept", str(PLAN), "--controller", "reference", "--quiet", "--report", str(tmp_path)]) == 0
    results = json.loads((tmp_path / "results.json").read_text())
    assert results["plant"] == "mts_press"
    assert results["criteria_failed"] == 0 and results["criteria_total"] >= 15
    overshoot = {
        step["name"]: criterion["value"]
        for step in results["steps"]
        for criterion in step["criteria"]
        if criterion["criterion"] == "overshoot_pct"
    }
    # the weak supply (configs/faults/mts_press_weak_supply.yaml) shows in its step's response
    assert overshoot["step 0 -> 1 mm"] < 1.0 < 5.0 < overshoot["weak supply, step 0 -> 1 mm"]


def test_the_plan_fails_a_controller_with_twenty_times_the_gain(tmp_path: Path) -> None:
    controller = "hil_plant.acceptance.testing_controllers:HighGainController"
    argv = [
        "accept",
        str(PLAN),
        "--controller",
        controller,
        "--quiet",
        "--no-plots",
        "--report",
        str(tmp_path),
    ]
    assert main(argv) == 1
    results = json.loads((tmp_path / "results.json").read_text())
    failed = {
        criterion["criterion"]
        for step in results["steps"]
        for criterion in step["criteria"]
        if criterion["verdict"] == "fail"
    }
    assert {"overshoot_pct", "settling_time_s"} <= failed


def test_the_damper_yield_effect_fault_adds_a_yield_force_with_the_velocitys_sign(tmp_path: Path) -> None:
    # kind: effect on the press: the library's load_friction form, attached for the run and ramped in
    scenario = str(config_dir() / "scenarios" / "mts_press_sine.yaml")
    script = str(FAULTS / "mts_press_damper_yield_effect.yaml")
    traces = {}
    for name, extra in (("clean", []), ("coil_on", ["--faults", script])):
        out = tmp_path / f"{name}.csv"
        assert main(["simulate", "mts_press", "--scenario", scenario, "--out", str(out), *extra]) == 0
        traces[name] = columns(out)
    t = traces["clean"]["time_s"]
    extra_force = traces["coil_on"]["force_N"] - traces["clean"]["force_N"]
    assert np.all(extra_force[t < 0.5] == 0.0)  # before the fault: the bare rig, bit for bit
    sliding = t > 1.0
    assert np.max(extra_force[sliding]) == pytest.approx(1200.0, rel=0.02)
    assert np.min(extra_force[sliding]) == pytest.approx(-1200.0, rel=0.02)
    velocity = np.gradient(traces["coil_on"]["position_mm"], t)
    fast = sliding & (np.abs(velocity) > 10.0)  # mm/s: well past the yield travel
    assert np.all(np.sign(extra_force[fast]) == np.sign(velocity[fast]))
