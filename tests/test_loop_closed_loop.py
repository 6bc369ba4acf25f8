"""The plant loop closed by the reference controller over a python-can virtual bus, in simulated
time: hst speed step, cylinder position step, determinism, bench setpoint and load messages."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from hil_plant.bus.plant_maps import PLANT_STATE_RUNNING
from hil_plant.config import load_config, resolve_config
from hil_plant.runtime.hooks import FrameHooks
from hil_plant.runtime.recorder import FRAMES_LOG, SIGNALS_CSV, RunRecorder
from hil_plant.runtime.rig import VirtualRig
from hil_plant.runtime.settings import LoopSettings


class ReadingTrace(FrameHooks):
    """Keeps one reading per frame, as the loop was about to encode it."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.values: list[float] = []

    def on_readings(self, t_s: float, readings: dict[str, float]) -> dict[str, float]:
        self.values.append(readings[self.name])
        return readings


def settle_metrics(trace: list[float], start: float, target: float, dt_s: float) -> tuple[float, float]:
    """(overshoot in % of the step, time in s after which the trace stays within 2 % of it)."""
    values = np.asarray(trace)
    span = target - start
    overshoot = max(0.0, float(np.max((values - target) / span)) * 100.0)
    outside = np.nonzero(np.abs(values - target) > 0.02 * abs(span))[0]
    settle_s = (outside[-1] + 1) * dt_s if outside.size else 0.0
    return overshoot, settle_s


def test_reference_controller_tracks_hst_speed_step() -> None:
    trace = ReadingTrace("speed_rad_s")
    with VirtualRig("hst", setpoint=50.0, hooks=trace) as rig:
        rig.run(1.5)
        summary = rig.summary()
        bench_speed = rig.bench_readings["speed_rad_s"]
    start = trace.values[0]
    assert start == pytest.approx(36.2, abs=0.5)  # the config's 3 mA operating point
    overshoot, settle_s = settle_metrics(trace.values, start, 50.0, 1e-3)
    assert trace.values[-1] == pytest.approx(50.0, abs=0.25)
    assert overshoot < 5.0
    assert settle_s < 0.6
    # What went over the bus agrees, to the DBC's 0.02 rad/s resolution.
    assert bench_speed == pytest.approx(trace.values[-1], abs=0.02)
    assert summary["state"] == "Running"
    assert summary["supervision"]["rx_timeouts"] == 0
    assert summary["bus"]["codec"]["rejected"] == 0
    assert summary["problems"]["internal_errors"] == 0


def test_reference_controller_tracks_cylinder_position_step() -> None:
    trace = ReadingTrace("position_mm")
    with VirtualRig("cylinder", setpoint=120.0, hooks=trace) as rig:
        rig.run(1.5)
        summary = rig.summary()
    start = trace.values[0]
    assert start == pytest.approx(100.0, abs=0.5)  # mid-stroke
    overshoot, settle_s = settle_metrics(trace.values, start, 120.0, 1e-3)
    assert trace.values[-1] == pytest.approx(120.0, abs=0.3)
    assert overshoot < 5.0
    assert settle_s < 0.3
    assert summary["state"] == "Running"
    assert summary["supervision"]["safe_entries"] == 0


def test_setpoint_message_from_the_bench_moves_the_controller() -> None:
    with VirtualRig("hst", setpoint=50.0) as rig:
        rig.send_bench("HstSetpoint", {"speed_setpoint_rad_s": 70.0}, at_s=0.2)
        rig.run(1.5)
        assert rig.controller is not None
        assert rig.controller.setpoint_from_bus
        assert rig.controller.setpoint == pytest.approx(70.0)
        assert rig.bench_readings["speed_rad_s"] == pytest.approx(70.0, abs=0.5)


def test_load_setpoint_message_changes_the_load_input() -> None:
    config = load_config(resolve_config("hst"))
    # No controller: a supervision that never times out keeps the config's 3 mA on the valve.
    settings = dataclasses.replace(LoopSettings.from_config(config), rx_timeout_cycles=10**6)
    with VirtualRig(config, controller=False, settings=settings) as rig:
        rig.run(0.2)
        speed_light = rig.loop.readings["speed_rad_s"]
        rig.send_bench("HstLoadSetpoint", {"load_resistance_Nsm5": 6.0e10})
        rig.run(1.0)
        assert rig.loop.commands["load_resistance_Nsm5"] == pytest.approx(6.0e10, rel=1e-6)
        # A stiffer load valve at the same valve current: the motor slows down.
        assert rig.loop.readings["speed_rad_s"] < speed_light - 5.0


def run_logged(folder: Path) -> tuple[bytes, bytes]:
    with VirtualRig("hst") as rig:
        rig.loop.recorder = RunRecorder(folder, rig.loop.csv_header(), channel="vcan0")
        rig.send_bench("HstLoadSetpoint", {"load_resistance_Nsm5": 2.0e10}, at_s=0.1)
        rig.run(0.3)
    return (folder / FRAMES_LOG).read_bytes(), (folder / SIGNALS_CSV).read_bytes()


def test_same_inputs_give_the_same_frame_log(tmp_path: Path) -> None:
    frames_a, signals_a = run_logged(tmp_path / "a")
    frames_b, signals_b = run_logged(tmp_path / "b")
    assert frames_a == frames_b
    assert signals_a == signals_b
    assert frames_a.count(b"\n") > 300


def test_plant_state_goes_running_with_the_first_command() -> None:
    with VirtualRig("hst") as rig:
        rig.run(0.01)
        assert rig.loop.state == PLANT_STATE_RUNNING
        changes = rig.summary()["state_changes"]
        assert changes[0]["state"] == "Running"
        # The controller's first command goes out after frame 0 and is decoded in frame 1.
        assert changes[0]["t_s"] == pytest.approx(0.001)
