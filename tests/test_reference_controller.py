"""The PID of hil_plant.controllers (anti-windup, derivative on measurement, tracking), the
reference controller node over the DBC, and tools/reference_controller.py driven by a simulated
clock on a virtual bus."""

from __future__ import annotations

import importlib.util
import itertools
import json
import os
import sys
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType

import can
import pytest

from hil_plant.bus.codec import FrameCodec, PlantCodec
from hil_plant.bus.plant_maps import PLANT_STATE_SAFE, default_signal_map
from hil_plant.controllers import PidController, PidGains, ReferenceController, reference_loop
from hil_plant.runtime.clock import SimulatedClock

TOOL = Path(__file__).resolve().parent.parent / "tools" / "reference_controller.py"
_numbers = itertools.count()


def channel() -> str:
    return f"hil_plant_ctl_{os.getpid()}_{next(_numbers)}"


def load_tool() -> ModuleType:
    spec = importlib.util.spec_from_file_location("reference_controller_tool", TOOL)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


# ------------------------------------------------------------------------------------------ PID


def test_proportional_and_integral_action() -> None:
    pid = PidController(PidGains(kp=2.0, ki=10.0), sample_s=0.001)
    assert pid.update(1.0, 0.0) == pytest.approx(2.0)
    # The integral of the first sample shows in the second.
    assert pid.update(1.0, 0.0) == pytest.approx(2.0 + 10.0 * 0.001)


def test_derivative_on_measurement_gives_no_kick_on_a_setpoint_step() -> None:
    pid = PidController(PidGains(kp=1.0, kd=0.5, derivative_filter_s=0.0), sample_s=0.01)
    pid.update(0.0, 0.0)
    # Setpoint steps, measurement still: only the proportional term moves.
    assert pid.update(10.0, 0.0) == pytest.approx(10.0)
    # Measurement moves by 1 in one sample: -Kd * 1 / dt.
    assert pid.update(10.0, 1.0) == pytest.approx(9.0 - 0.5 * 1.0 / 0.01)


def test_derivative_filter_smooths_the_rate() -> None:
    pid = PidController(PidGains(kp=0.0, kd=1.0, derivative_filter_s=0.01), sample_s=0.001)
    pid.update(0.0, 0.0)
    first = pid.update(0.0, 1.0)
    # Unfiltered it would be -1000; the 10 ms filter passes dt / (tau + dt) of it.
    assert first == pytest.approx(-1000.0 * 0.001 / 0.011)


def test_anti_windup_keeps_the_integral_inside_the_limits_and_recovers_fast() -> None:
    gains = PidGains(kp=1.0, ki=50.0, output_min=-10.0, output_max=10.0, tracking_s=0.01)
    pid = PidController(gains, sample_s=0.001)
    for _ in range(10_000):  # 10 s against a plant that cannot follow
        output = pid.update(100.0, 0.0)
    assert output == 10.0
    assert pid.integral <= 10.0
    # The error reverses: without anti-windup the integral would hold the output at the limit for
    # seconds; with it the output leaves the limit in a few samples.
    samples = 0
    while pid.update(-1.0, 0.0) >= 10.0:
        samples += 1
        assert samples < 50
    assert samples < 50


def test_tracking_mode_holds_the_integral() -> None:
    pid = PidController(PidGains(kp=1.0, ki=10.0), sample_s=0.001)
    pid.update(1.0, 0.0)
    held = pid.integral
    for _ in range(100):
        pid.update(1.0, 0.0, integrate=False)
    assert pid.integral == held


def test_reset_is_bumpless() -> None:
    pid = PidController(PidGains(kp=1.0, ki=1.0, output_min=-5, output_max=5), sample_s=0.001)
    pid.reset(3.0)
    assert pid.update(0.0, 0.0) == pytest.approx(3.0)
    pid.reset(50.0)
    assert pid.integral == 5.0


@pytest.mark.parametrize(
    "changes",
    [{"kp": -1.0}, {"ki": float("nan")}, {"output_min": 1.0, "output_max": 0.0}, {"tracking_s": 0.0}],
)
def test_bad_gains_are_refused(changes: dict[str, float]) -> None:
    values: dict[str, float] = {"kp": 1.0, **changes}
    with pytest.raises(ValueError):
        PidGains(**values)


def test_tuned_gains_are_the_documented_ones() -> None:
    hst = reference_loop("hst")
    assert (hst.gains.kp, hst.gains.ki, hst.gains.kd) == (0.2, 4.0, 0.0)
    assert hst.command_name == "valve_current_mA" and hst.measurement_name == "speed_rad_s"
    cylinder = reference_loop("cylinder")
    assert (cylinder.gains.kp, cylinder.gains.ki, cylinder.gains.kd) == (5.0, 2.0, 0.05)
    assert cylinder.command_name == "valve_cmd_pct" and cylinder.measurement_name == "position_mm"
    press = reference_loop("mts_press")
    assert (press.gains.kp, press.gains.ki, press.gains.kd) == (1.0, 40.0, 0.0)
    assert press.command_name == "position_cmd_mm" and press.measurement_name == "position_mm"


# ------------------------------------------------------------------------------------------ node


@pytest.fixture
def bus_pair() -> Iterator[tuple[can.BusABC, can.BusABC]]:
    name = channel()
    controller_bus = can.Bus(interface="virtual", channel=name)
    plant_bus = can.Bus(interface="virtual", channel=name)
    yield controller_bus, plant_bus
    controller_bus.shutdown()
    plant_bus.shutdown()


def test_node_sends_protected_commands_the_plant_accepts(bus_pair: tuple[can.BusABC, can.BusABC]) -> None:
    controller_bus, plant_bus = bus_pair
    controller = ReferenceController("hst", controller_bus)
    plant_codec = PlantCodec(default_signal_map("hst"))
    for k in range(40):
        controller.step(k * 0.001)
    frames = []
    while (frame := plant_bus.recv(timeout=0.0)) is not None:
        frames.append(frame)
    assert len(frames) == 40
    assert all(plant_codec.decode(frame) == "HstValveCmd" for frame in frames)
    # Nothing measured yet: the safe command.
    assert plant_codec.commands["valve_current_mA"] == 0.0
    assert controller.summary()["frames_sent"] == 40


def test_node_runs_at_its_cycle_when_stepped_faster(bus_pair: tuple[can.BusABC, can.BusABC]) -> None:
    controller_bus, _ = bus_pair
    controller = ReferenceController("hst", controller_bus)
    for k in range(40):  # a 2 kHz plant loop steps its peers every 0.5 ms
        controller.step(k * 0.0005)
    assert controller.frames_sent == 20


def test_node_stepped_slower_integrates_the_time_that_passed(bus_pair: tuple[can.BusABC, can.BusABC]) -> None:
    controller_bus, plant_bus = bus_pair
    signal_map = default_signal_map("hst")
    plant_side = FrameCodec(signal_map, tx_messages=["HstFeedbackFast"], rx_messages=[])
    controller = ReferenceController("hst", controller_bus, setpoint=50.0)
    plant_bus.send(plant_side.encode_message("HstFeedbackFast", {"speed_rad_s": 40.0}))
    controller.step(0.0)
    controller.step(0.010)  # a 100 Hz loop: ten cycles passed
    assert controller.pid.integral == pytest.approx(4.0 * 10.0 * (0.001 + 0.010))
    controller.step(1.0)  # a stall of a second integrates at most 20 cycles
    assert controller.pid.integral == pytest.approx(4.0 * 10.0 * (0.011 + 0.020))


def test_node_controls_on_readings_and_takes_the_bench_setpoint(
    bus_pair: tuple[can.BusABC, can.BusABC],
) -> None:
    controller_bus, plant_bus = bus_pair
    signal_map = default_signal_map("hst")
    plant_side = FrameCodec(
        signal_map, tx_messages=["HstFeedbackFast", "PlantStatus", "HstSetpoint"], rx_messages=[]
    )
    controller = ReferenceController("hst", controller_bus, setpoint=50.0)
    plant_bus.send(plant_side.encode_message("HstFeedbackFast", {"speed_rad_s": 40.0}))
    controller.step(0.0)
    assert controller.measurement == pytest.approx(40.0)
    assert controller.command == pytest.approx(0.2 * 10.0)
    plant_bus.send(plant_side.encode_message("HstSetpoint", {"speed_setpoint_rad_s": 60.0}))
    controller.step(0.001)
    assert controller.setpoint == pytest.approx(60.0) and controller.setpoint_from_bus
    # While the plant says Safe (it ignores the command) the integral is held.
    plant_bus.send(plant_side.encode_message("PlantStatus", {"plant_state": PLANT_STATE_SAFE}))
    controller.step(0.002)
    held = controller.pid.integral
    controller.step(0.003)
    assert controller.pid.integral == held


# ------------------------------------------------------------------------------------------ tool


def test_tool_runs_on_a_simulated_clock(capsys: pytest.CaptureFixture[str]) -> None:
    tool = load_tool()
    name = channel()
    listener = can.Bus(interface="virtual", channel=name)
    try:
        status = tool.main(
            ["--plant", "cylinder", "--interface", "virtual", "--channel", name, "--duration", "0.05"],
            clock=SimulatedClock(),
        )
        frames = []
        while (frame := listener.recv(timeout=0.0)) is not None:
            frames.append(frame)
    finally:
        listener.shutdown()
    assert status == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["frames_sent"] == 50
    assert summary["setpoint"] == 120.0
    assert summary["scheduler"]["frames"] == 51
    codec = PlantCodec(default_signal_map("cylinder"))
    assert [codec.decode(frame) for frame in frames] == ["CylValveCmd"] * 50


def test_tool_gain_overrides(capsys: pytest.CaptureFixture[str]) -> None:
    tool = load_tool()
    args = [
        "--interface",
        "virtual",
        "--channel",
        channel(),
        "--duration",
        "0.01",
        "--kp",
        "0.5",
        "--ki",
        "0",
    ]
    assert tool.main(args, clock=SimulatedClock()) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["gains"] == {"kp": 0.5, "ki": 0.0, "kd": 0.0}


@pytest.mark.parametrize(
    "args",
    [
        ["--plant", "nosuch"],
        ["--duration", "-1", "--interface", "virtual"],
        ["--kp", "nan", "--interface", "virtual"],
        ["--ki", "-2", "--interface", "virtual"],
        ["--interface", "pcan"],  # no default channel for it
    ],
)
def test_tool_bad_arguments_exit_2(args: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    tool = load_tool()
    try:
        status = tool.main(args, clock=SimulatedClock())
    except SystemExit as exit_:
        status = int(exit_.code or 0)
    assert status == 2
    assert capsys.readouterr().err.startswith("error:")


def test_tool_bus_that_cannot_be_opened_exits_3(capsys: pytest.CaptureFixture[str]) -> None:
    tool = load_tool()
    assert tool.main(["--interface", "socketcan", "--channel", "nosuchcan9"], clock=SimulatedClock()) == 3
    assert capsys.readouterr().err.startswith("error: bus:")
