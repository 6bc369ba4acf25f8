"""RX-timeout supervision (safe state and recovery) and the test bench's PlantControl and
FaultTrigger messages, on the in-process rig in simulated time."""

from __future__ import annotations

import dataclasses
from typing import Any

import can
import numpy as np
import pytest

from hil_plant.bus.plant_maps import (
    BENCH_COMMAND_PAUSE,
    BENCH_COMMAND_RESET,
    BENCH_COMMAND_RUN,
    PLANT_STATE_FAULT,
    PLANT_STATE_INIT,
    PLANT_STATE_PAUSED,
    PLANT_STATE_RUNNING,
    PLANT_STATE_SAFE,
)
from hil_plant.config import load_config, resolve_config
from hil_plant.runtime.hooks import FrameHooks
from hil_plant.runtime.rig import VirtualRig
from hil_plant.runtime.settings import LoopSettings
from hil_plant.runtime.supervision import RxTimeoutSupervisor, timeout_frames


def test_timeout_frames_from_cycles_cycle_time_and_rate() -> None:
    assert timeout_frames(3, 1.0, 1000.0) == 3
    assert timeout_frames(3, 1.0, 2000.0) == 6
    assert timeout_frames(1, 20.0, 1000.0) == 20
    assert timeout_frames(3, 1.0, 300.0) == 1
    with pytest.raises(ValueError):
        timeout_frames(0, 1.0, 1000.0)


def test_supervisor_counts_timeouts_and_recoveries() -> None:
    supervisor = RxTimeoutSupervisor({"Cmd": 3})
    assert [supervisor.check(k) for k in range(4)] == [False, False, False, True]
    supervisor.valid("Cmd", 4)
    assert supervisor.check(4) is False
    assert (supervisor.timeouts, supervisor.recoveries) == (1, 1)
    supervisor.valid("Other", 5)  # not supervised: ignored
    assert supervisor.check(7) is True
    supervisor.reset(7)
    assert supervisor.check(9) is False


def test_rx_timeout_safe_state_and_recovery_hst() -> None:
    with VirtualRig("hst", setpoint=50.0) as rig:
        loop = rig.loop
        rig.run(0.5)
        assert loop.state == PLANT_STATE_RUNNING
        assert loop.commands["valve_current_mA"] > 3.0
        rig.controller_enabled = False
        # The last command (sent after frame 499) arrives in frame 500; frames 501 and 502 miss one
        # each, frame 503 is the third cycle without a valid command.
        rig.run(0.003)
        assert loop.state == PLANT_STATE_RUNNING
        rig.run(0.001)
        assert loop.state == PLANT_STATE_SAFE
        assert loop.commands["valve_current_mA"] == 0.0
        speed_at_timeout = loop.readings["speed_rad_s"]
        rig.run(0.3)
        # The status message (20 ms) told the bench, and the motor coasts down with the valve shut.
        assert rig.bench_readings["plant_state"] == PLANT_STATE_SAFE
        assert rig.bench_readings["rx_timeout"] == 1
        assert loop.readings["speed_rad_s"] < speed_at_timeout - 10.0
        rig.controller_enabled = True
        rig.run(1.5)
        assert loop.state == PLANT_STATE_RUNNING
        assert rig.bench_readings["rx_timeout"] == 0
        assert rig.bench_readings["plant_state"] == PLANT_STATE_RUNNING
        assert loop.readings["speed_rad_s"] == pytest.approx(50.0, abs=0.5)
        supervision = rig.summary()["supervision"]
    assert supervision["rx_timeouts"] == 1
    assert supervision["recoveries"] == 1
    assert supervision["safe_entries"] == 1
    assert not supervision["rx_timeout_now"]


def test_cylinder_holds_position_in_safe_state() -> None:
    with VirtualRig("cylinder", setpoint=120.0) as rig:
        rig.run(1.0)
        rig.controller_enabled = False
        rig.run(0.2)
        assert rig.loop.state == PLANT_STATE_SAFE
        assert rig.loop.commands["valve_cmd_pct"] == 0.0
        # A critical-centre valve at 0 % closes both ports: the piston stays (null leakage aside).
        assert rig.loop.readings["position_mm"] == pytest.approx(120.0, abs=1.0)


def test_no_controller_init_then_safe_after_the_timeout() -> None:
    with VirtualRig("hst", controller=False) as rig:
        # Counting starts at frame 0 as if a command had come then: frame 3 is the third cycle
        # without one.
        rig.run(0.003)
        assert rig.loop.state == PLANT_STATE_INIT
        assert rig.loop.commands["valve_current_mA"] == 3.0  # the config's initial input
        rig.run(0.001)
        assert rig.loop.state == PLANT_STATE_SAFE
        assert rig.loop.commands["valve_current_mA"] == 0.0


def test_rx_timeout_cycles_from_settings_and_loop_rate() -> None:
    config = load_config(resolve_config("hst"))
    fast = dataclasses.replace(config, solver=dataclasses.replace(config.solver, frame_s=0.0005))
    settings = dataclasses.replace(LoopSettings.from_config(fast), rx_timeout_cycles=5)
    with VirtualRig(fast, controller=False, settings=settings) as rig:
        assert rig.loop.supervisor.limits_frames == {"HstValveCmd": 10}
        rig.run(0.005)
        assert rig.loop.state == PLANT_STATE_INIT
        rig.run(0.0005)
        assert rig.loop.state == PLANT_STATE_SAFE


class GarbageController:
    """A controller that sends valve commands of zeros: the CRC byte never matches."""

    def __init__(self, rig: VirtualRig) -> None:
        self.rig = rig

    def __call__(self, t_s: float) -> None:
        self.rig.bench_bus.send(can.Message(arbitration_id=0x100, is_extended_id=False, data=bytes(8)))


def test_a_controller_sending_only_rejected_frames_counts_as_absent() -> None:
    with VirtualRig("hst", controller=False) as rig:
        rig.loop.peers.insert(0, GarbageController(rig))
        rig.run(0.01)
        assert rig.loop.state == PLANT_STATE_SAFE
        codec = rig.summary()["bus"]["codec"]
        assert codec["bad_crc"] >= 9
        assert codec["accepted"] == 0


def test_pause_freezes_the_model_and_run_resumes() -> None:
    with VirtualRig("hst") as rig:
        loop = rig.loop
        rig.run(0.2)
        rig.send_bench("PlantControl", {"bench_command": BENCH_COMMAND_PAUSE})
        rig.run(0.05)
        assert loop.state == PLANT_STATE_PAUSED
        frozen = loop.x.copy()
        sent_before = loop.tx_frames
        rig.run(0.1)
        np.testing.assert_array_equal(loop.x, frozen)
        assert loop.tx_frames > sent_before  # readings (held) and the status keep going out
        assert rig.bench_readings["plant_state"] == PLANT_STATE_PAUSED
        rig.send_bench("PlantControl", {"bench_command": BENCH_COMMAND_RUN})
        rig.run(0.05)
        assert loop.state == PLANT_STATE_RUNNING
        assert not np.array_equal(loop.x, frozen)


def test_plant_control_acts_on_a_change_of_command_only() -> None:
    with VirtualRig("hst") as rig:
        for k in range(5):  # the bench repeats its command every 100 ms
            rig.send_bench("PlantControl", {"bench_command": BENCH_COMMAND_PAUSE}, at_s=0.1 * k)
        rig.run(0.6)
        assert rig.summary()["bench"]["commands"] == 1
        assert rig.loop.state == PLANT_STATE_PAUSED


def test_reset_returns_to_the_initial_state_and_clears_a_fault() -> None:
    with VirtualRig("hst") as rig:
        loop = rig.loop
        x0 = loop.x.copy()
        rig.run(0.3)
        loop.states.enter_fault(loop.time_s, "test: forced")
        rig.run(0.05)
        assert loop.state == PLANT_STATE_FAULT
        rig.send_bench("PlantControl", {"bench_command": BENCH_COMMAND_RESET})
        rig.run(0.001)  # sent after this frame
        rig.run(0.001)  # decoded here: reset, then stepped once from x0
        assert loop.fault_reason is None
        assert loop.state in (PLANT_STATE_INIT, PLANT_STATE_RUNNING)
        assert loop.x[4] == pytest.approx(x0[4], abs=0.5)  # speed back near the initial 36 rad/s
        rig.run(1.0)
        assert loop.state == PLANT_STATE_RUNNING
        summary = rig.summary()
    assert summary["bench"]["resets"] == 1
    assert any(change.get("reason") == "bench reset" for change in summary["state_changes"])


class FaultSwitch(FrameHooks):
    """Records bench fault triggers and reports them as active fault bits."""

    def __init__(self) -> None:
        self.calls: list[tuple[float, int, bool, float]] = []
        self.active: set[int] = set()

    def on_bench_fault(self, t_s: float, fault_id: int, on: bool, value: float) -> None:
        self.calls.append((t_s, fault_id, on, value))
        if on:
            self.active.add(fault_id)
        else:
            self.active.discard(fault_id)

    def active_fault_bits(self) -> int:
        return sum(1 << fault_id for fault_id in self.active)

    def events(self) -> list[dict[str, Any]]:
        return [{"t_s": t, "fault_id": i, "on": on, "value": v} for t, i, on, v in self.calls]


def test_fault_trigger_reaches_the_hook_and_the_status_message() -> None:
    hooks = FaultSwitch()
    with VirtualRig("hst", hooks=hooks) as rig:
        rig.send_bench("FaultTrigger", {"fault_id": 3, "fault_on": 1, "fault_value": 2.5}, at_s=0.1)
        rig.run(0.2)
        assert hooks.calls == [(pytest.approx(0.101), 3, True, 2.5)]
        assert rig.bench_readings["active_faults"] == 1 << 3
        rig.send_bench("FaultTrigger", {"fault_id": 3, "fault_on": 0, "fault_value": 0.0})
        rig.run(0.1)
        assert rig.bench_readings["active_faults"] == 0
        summary = rig.summary()
    assert summary["bench"]["fault_triggers"] == 2
    assert [event["on"] for event in summary["fault_events"]] == [True, False]
