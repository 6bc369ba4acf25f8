"""Non-finite state -> Fault with nothing non-finite on the bus; the hook points of the loop, their
order, and that a failing hook or peer is counted and never stops the plant."""

from __future__ import annotations

import dataclasses
from functools import cache
from typing import Any

import can
import numpy as np
import pytest
from can.interfaces.virtual import VirtualBus

from hil_plant.bus.plant_maps import PLANT_STATE_FAULT, PLANT_STATE_RUNNING, PLANT_STATE_SAFE
from hil_plant.config import load_config, resolve_config
from hil_plant.models.base import FloatArray, ModelParams
from hil_plant.runtime.hooks import FrameHooks
from hil_plant.runtime.rig import VirtualRig
from hil_plant.solver.simulate import steady_state

PLANT_STATUS_ID = 0x1A0
HST_READING_IDS = {0x180, 0x190, 0x191}


@cache
def hst_initial_state() -> FloatArray:
    config = load_config(resolve_config("hst"))
    return steady_state(config.model, config.params, config.model.input_vector(config.initial_inputs))


def break_solver_at(rig: VirtualRig, t_fail_s: float) -> None:
    """From plant time ``t_fail_s`` on, the solver's step leaves NaN and reports it."""
    loop = rig.loop
    real_step = loop.solver.step

    def step(x: FloatArray, u: FloatArray) -> bool:
        if loop.time_s >= t_fail_s - 1e-12:
            x[:] = np.nan
            return False
        return real_step(x, u)

    loop.solver.step = step  # type: ignore[method-assign]


def test_non_finite_state_enters_fault_and_only_the_status_goes_out() -> None:
    with VirtualRig("hst", initial_state=hst_initial_state(), capture=True) as rig:
        break_solver_at(rig, 0.1)
        rig.run(0.2)
        loop = rig.loop
        assert loop.state == PLANT_STATE_FAULT
        assert loop.fault_reason is not None and "non-finite" in loop.fault_reason
        assert "t = 0.100000 s" in loop.fault_reason
        # The state was rolled back to the last finite one, and it stays there.
        assert np.all(np.isfinite(loop.x))
        assert all(np.isfinite(value) for value in loop.readings.values())
        summary = rig.summary()
    codec = summary["bus"]["codec"]
    assert sum(codec["non_finite"].values()) == 0
    assert summary["state"] == "Fault"
    assert summary["problems"]["fault_entries"] == 1
    assert rig.bench_readings["plant_state"] == PLANT_STATE_FAULT


def test_after_a_fault_readings_stop_and_status_says_fault() -> None:
    with VirtualRig("hst", initial_state=hst_initial_state()) as rig:
        sniffer = can.Bus(interface="virtual", channel=rig.channel)
        try:
            rig.run(0.1)
            while sniffer.recv(timeout=0.0) is not None:
                pass
            break_solver_at(rig, rig.loop.time_s + 0.001)
            rig.run(0.1)
            seen: list[can.Message] = []
            while (frame := sniffer.recv(timeout=0.0)) is not None:
                seen.append(frame)
        finally:
            sniffer.shutdown()
    plant_frames = [f for f in seen if f.arbitration_id in HST_READING_IDS | {PLANT_STATUS_ID}]
    # The step of frame 100 fails: from that frame on only PlantStatus goes out (every 20 ms).
    readings_after = [f for f in plant_frames if f.arbitration_id in HST_READING_IDS]
    assert readings_after == []
    statuses = [f for f in plant_frames if f.arbitration_id == PLANT_STATUS_ID]
    assert len(statuses) == 5
    # PlantStatus.State is bits 12..15: the high nibble of byte 1.
    assert all((f.data[1] >> 4) == PLANT_STATE_FAULT for f in statuses)


class PoisonReading(FrameHooks):
    """Makes a reading NaN from ``at_s`` on (a broken fault layer)."""

    def __init__(self, at_s: float) -> None:
        self.at_s = at_s

    def on_readings(self, t_s: float, readings: dict[str, float]) -> dict[str, float]:
        if t_s >= self.at_s:
            readings["p_motor_in_bar"] = float("nan")
        return readings


def test_non_finite_reading_from_a_hook_is_never_encoded() -> None:
    with VirtualRig("hst", hooks=PoisonReading(0.05), initial_state=hst_initial_state()) as rig:
        rig.run(0.1)
        summary = rig.summary()
    assert summary["state"] == "Fault"
    assert "p_motor_in_bar" in summary["fault_reason"]
    assert sum(summary["bus"]["codec"]["non_finite"].values()) == 0


class CallOrder(FrameHooks):
    def __init__(self) -> None:
        self.calls: list[tuple[float, str]] = []
        self.started: list[float] = []

    def on_start(self, config: Any, rate_hz: float) -> None:
        self.started.append(rate_hz)

    def on_rx_frames(self, t_s: float, frames: list[can.Message]) -> list[can.Message]:
        self.calls.append((t_s, "on_rx_frames"))
        return frames

    def on_bench_fault(self, t_s: float, fault_id: int, on: bool, value: float) -> None:
        self.calls.append((t_s, "on_bench_fault"))

    def on_commands(self, t_s: float, commands: dict[str, float]) -> dict[str, float]:
        self.calls.append((t_s, "on_commands"))
        return commands

    def on_params(self, t_s: float) -> ModelParams | None:
        self.calls.append((t_s, "on_params"))
        return None

    def on_readings(self, t_s: float, readings: dict[str, float]) -> dict[str, float]:
        self.calls.append((t_s, "on_readings"))
        return readings

    def on_tx_frames(self, t_s: float, frames: list[can.Message]) -> list[can.Message]:
        self.calls.append((t_s, "on_tx_frames"))
        return frames


def test_hooks_are_called_in_order_every_frame() -> None:
    hooks = CallOrder()
    with VirtualRig("hst", hooks=hooks, initial_state=hst_initial_state()) as rig:
        rig.send_bench("FaultTrigger", {"fault_id": 1, "fault_on": 1, "fault_value": 0.0}, at_s=0.002)
        rig.run(0.005)
    assert hooks.started == [1000.0]
    frames: dict[float, list[str]] = {}
    for t_s, name in hooks.calls:
        frames.setdefault(round(t_s, 6), []).append(name)
    per_frame = ["on_rx_frames", "on_commands", "on_params", "on_readings", "on_tx_frames"]
    assert sorted(frames) == [0.0, 0.001, 0.002, 0.003, 0.004]
    for t_s, names in frames.items():
        expected = list(per_frame)
        if t_s == 0.003:  # sent after frame 2, decoded in frame 3
            expected.insert(1, "on_bench_fault")
        assert names == expected, t_s


class Override(FrameHooks):
    """Forces the valve current and swaps the parameter set once."""

    def __init__(self, params: ModelParams) -> None:
        self.params = params

    def on_commands(self, t_s: float, commands: dict[str, float]) -> dict[str, float]:
        commands["valve_current_mA"] = 6.0
        return commands

    def on_params(self, t_s: float) -> ModelParams | None:
        return self.params if t_s >= 0.01 else None


def test_hooks_change_commands_and_parameters() -> None:
    config = load_config(resolve_config("hst"))
    heavy = config.with_params({"J_kgm2": 0.05}, "test").params
    hooks = Override(heavy)
    with VirtualRig(config, hooks=hooks, initial_state=hst_initial_state()) as rig:
        set_params_calls: list[ModelParams] = []
        real_set_params = rig.loop.solver.set_params

        def counting_set_params(params: ModelParams) -> None:
            set_params_calls.append(params)
            real_set_params(params)

        rig.loop.solver.set_params = counting_set_params  # type: ignore[method-assign]
        rig.run(0.05)
        assert rig.loop.commands["valve_current_mA"] == 6.0
        assert rig.loop.solver.params is heavy
        # The same object returned every frame is applied once.
        assert set_params_calls == [heavy]


class DropTx(FrameHooks):
    def on_tx_frames(self, t_s: float, frames: list[can.Message]) -> list[can.Message]:
        return [f for f in frames if f.arbitration_id != 0x180]


class DropRx(FrameHooks):
    """Cuts the controller's wire from ``at_s`` on."""

    def on_rx_frames(self, t_s: float, frames: list[can.Message]) -> list[can.Message]:
        return [] if t_s >= 0.1 else frames


def test_tx_hook_drops_frames_before_the_bus() -> None:
    with VirtualRig("hst", hooks=DropTx(), initial_state=hst_initial_state(), capture=True) as rig:
        rig.run(0.05)
        ids = {f.arbitration_id for f in rig.captured}
    assert 0x180 not in ids
    assert PLANT_STATUS_ID in ids


def test_rx_hook_cutting_the_commands_leads_to_the_safe_state() -> None:
    with VirtualRig("hst", hooks=DropRx(), initial_state=hst_initial_state()) as rig:
        rig.run(0.2)
        assert rig.loop.state == PLANT_STATE_SAFE


class Exploding(FrameHooks):
    def on_rx_frames(self, t_s: float, frames: list[can.Message]) -> list[can.Message]:
        raise RuntimeError("rx")

    def on_commands(self, t_s: float, commands: dict[str, float]) -> dict[str, float]:
        raise RuntimeError("commands")

    def on_params(self, t_s: float) -> ModelParams | None:
        raise RuntimeError("params")

    def on_readings(self, t_s: float, readings: dict[str, float]) -> dict[str, float]:
        raise RuntimeError("readings")

    def on_tx_frames(self, t_s: float, frames: list[can.Message]) -> list[can.Message]:
        raise RuntimeError("tx")

    def active_fault_bits(self) -> int:
        raise RuntimeError("bits")

    def events(self) -> list[dict[str, Any]]:
        raise RuntimeError("events")


def test_failing_hooks_and_peers_are_counted_and_the_plant_runs_on() -> None:
    def broken_peer(t_s: float) -> None:
        raise ValueError("peer")

    with VirtualRig(
        "hst", hooks=Exploding(), initial_state=hst_initial_state(), extra_peers=[broken_peer]
    ) as rig:
        rig.run(1.0)
        summary = rig.summary()
        assert rig.loop.state == PLANT_STATE_RUNNING
        assert rig.loop.readings["speed_rad_s"] == pytest.approx(50.0, abs=1.0)
    errors = summary["problems"]["hook_errors"]
    for name in ("on_rx_frames", "on_commands", "on_params", "on_readings", "on_tx_frames"):
        assert errors[name] == 1000, name
    assert errors["active_fault_bits"] >= 1000
    assert summary["problems"]["peer_errors"] == 1000
    assert summary["problems"]["internal_errors"] == 0
    assert summary["fault_events"] == []


class BreakableBus(VirtualBus):
    """A virtual bus whose every call fails once ``broken`` is set, as after ``ip link del``."""

    broken = False

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if self.broken:
            raise can.CanOperationError("Failed to transmit: No such device [Error Code 19]")
        super().send(msg, timeout)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if self.broken:
            raise can.CanOperationError("Error receiving: No such device [Error Code 19]")
        result: tuple[can.Message | None, bool] = super()._recv_internal(timeout)
        return result


@pytest.mark.parametrize("on_loss", ["stop", "continue"])
def test_lost_bus_stops_the_run_or_is_counted(on_loss: str) -> None:
    from hil_plant.runtime.clock import SimulatedClock
    from hil_plant.runtime.loop import PlantLoop
    from hil_plant.runtime.settings import LoopSettings

    config = load_config(resolve_config("hst"))
    settings = dataclasses.replace(LoopSettings.from_config(config), on_loss=on_loss, loss_timeout_s=0.5)
    bus = BreakableBus(channel=f"breakable_{on_loss}")
    try:
        loop = PlantLoop(config, bus, SimulatedClock(), settings=settings, initial_state=hst_initial_state())
        loop.run(0.2)
        bus.broken = True
        frames = loop.run(2.0)
        summary = loop.summary()
    finally:
        bus.shutdown()
    lost = summary["bus"]
    assert lost["lost"] is True
    assert "No such device" in lost["lost_reason"]
    assert lost["tx_errors"] > 0 and lost["rx_errors"] > 0
    assert any(change.get("event") == "bus lost" for change in summary["state_changes"])
    if on_loss == "stop":
        assert frames == 501  # 0.5 s of failing calls, then the loop stops by itself
        assert loop.stop_requested
    else:
        assert frames == 2000
        assert not loop.stop_requested


def test_non_finite_model_reading_without_hooks_enters_fault() -> None:
    with VirtualRig("hst", initial_state=hst_initial_state()) as rig:
        loop = rig.loop
        real_readings = loop.solver.readings

        def readings(x: FloatArray, u: FloatArray) -> FloatArray:
            values = real_readings(x, u).copy()
            if loop.time_s >= 0.05:
                values[1] = np.inf  # p_motor_in_bar
            return values

        loop.solver.readings = readings  # type: ignore[method-assign]
        rig.run(0.1)
        summary = rig.summary()
    assert summary["state"] == "Fault"
    assert "p_motor_in_bar" in summary["fault_reason"]
    assert sum(summary["bus"]["codec"]["non_finite"].values()) == 0
    assert sum(summary["bus"]["codec"]["saturations"].values()) == 0
