"""A fault switched on and off by the test bench over a real kernel SocketCAN ``vcan0``.

``hil-plant run --interface socketcan --channel vcan0 --faults F`` runs as its own process with a
script whose speed-sensor fault waits for FaultTrigger FaultId 5 (``on_bench: 5``, the FaultValue
is the stuck value). can-utils are the independent peers: ``cansend`` sends the FaultTrigger frames
(CRC and alive counter from ``hil_plant.bus.e2e``), ``candump -L`` records what the plant sends.
Shown: the plant's speed frames carry the stuck value and PlantStatus.ActiveFaults has bit 5 while
the fault is on; both go back when the bench switches it off; the run's summary records the start
and the end.

Inside the emulated VM Python is slow: nothing waits a fixed time, every wait polls a file with a
generous time-out, and the checks are on function, never on timing. The plant runs at 50 Hz, as in
``test_vcan_loop``: the guest cannot keep the 1 kHz default, and reading the candump of a 1 kHz
plant every quarter second kept its CPU busy (the test took five minutes).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Any

import can
import pytest

from hil_plant.bus.dbc import e2e_data_id, load_dbc
from hil_plant.bus.e2e import e2e_crc

from .children import CHANNEL, Child, candump_frames, child_env, require_tool, wait_for

pytestmark = pytest.mark.vcan

READY_TIMEOUT_S = 600.0  # the plant's first start in the guest compiles its model
EVENT_TIMEOUT_S = 180.0
FAULT_ID = 5
STUCK_SPEED_RAD_S = 12.5
HST_FEEDBACK_FAST = 0x180
PLANT_STATUS = 0x1A0
FAULT_TRIGGER = 0x201
# The newest frames are read only: the dump grows by tens of kB per second.
DUMP_TAIL_BYTES = 40_000

SCRIPT = f"""\
description: speed sensor stuck at the bench's FaultValue while FaultTrigger {FAULT_ID} is on
faults:
  - id: bench_stuck_speed
    kind: stuck
    target: speed_rad_s
    value: 0.0
    on_bench: {FAULT_ID}
    bench_value: true
"""


def fault_trigger_frame(on: bool, value: float, counter: int) -> str:
    """``cansend`` text of a FaultTrigger frame with a valid E2E CRC and alive counter."""
    message = load_dbc().message("FaultTrigger")
    raw = {"Crc": 0, "AliveCounter": counter, "FaultOn": int(on), "FaultId": FAULT_ID, "FaultValue": value}
    payload = bytearray(message.encode(raw, scaling=False, strict=False))
    payload[0] = e2e_crc(payload, 0, e2e_data_id(message))
    return f"{FAULT_TRIGGER:03X}#{payload.hex().upper()}"


def latest(frames: list[can.Message], frame_id: int) -> dict[str, Any] | None:
    for frame in reversed(frames):
        if frame.arbitration_id == frame_id:
            decoded = load_dbc().database.decode_message(frame_id, bytes(frame.data), decode_choices=False)
            assert isinstance(decoded, dict)
            return decoded
    return None


def test_a_fault_trigger_from_cansend_switches_a_fault_in_the_running_plant(tmp_path: Path) -> None:
    cansend = require_tool("cansend")
    candump = require_tool("candump")
    script = tmp_path / "bench_fault.yaml"
    script.write_text(SCRIPT)
    env = child_env(tmp_path / "numba_cache")
    dump_path = tmp_path / "candump.out"
    dump = Child([candump, "-L", CHANNEL], tmp_path, "candump", env)
    plant_command = [
        sys.executable, "-m", "hil_plant.cli", "run", "hst", "--json",
        "--interface", "socketcan", "--channel", CHANNEL, "--no-controller", "--duration", "0",
        "--rate-hz", "50", "--rx-timeout-cycles", "1000000", "--log", str(tmp_path / "plant"),
        "--faults", str(script),
    ]  # fmt: skip
    plant = Child(plant_command, tmp_path, "plant", env)
    try:

        def status() -> dict[str, Any] | None:
            return latest(candump_frames(dump_path, max_bytes=DUMP_TAIL_BYTES), PLANT_STATUS)

        wait_for("plant up", lambda: status() is not None, READY_TIMEOUT_S, plant)
        before = status()
        assert before is not None and before["ActiveFaults"] == 0

        mark = dump_path.stat().st_size
        subprocess.run(
            [cansend, CHANNEL, fault_trigger_frame(True, STUCK_SPEED_RAD_S, 0)], check=True, timeout=60
        )

        def fault_on() -> bool:
            frames = candump_frames(dump_path, mark, DUMP_TAIL_BYTES)
            state, fast = latest(frames, PLANT_STATUS), latest(frames, HST_FEEDBACK_FAST)
            return bool(
                state
                and fast
                and state["ActiveFaults"] == 1 << FAULT_ID
                and abs(fast["Speed"] - STUCK_SPEED_RAD_S) < 0.01
            )

        wait_for("fault on: stuck speed and ActiveFaults bit 5", fault_on, EVENT_TIMEOUT_S, plant)

        mark = dump_path.stat().st_size
        subprocess.run([cansend, CHANNEL, fault_trigger_frame(False, 0.0, 1)], check=True, timeout=60)

        def fault_off() -> bool:
            frames = candump_frames(dump_path, mark, DUMP_TAIL_BYTES)
            state, fast = latest(frames, PLANT_STATUS), latest(frames, HST_FEEDBACK_FAST)
            # the open-loop motor runs at about 36 rad/s on the config's 3 mA
            return bool(state and fast and state["ActiveFaults"] == 0 and fast["Speed"] > 30.0)

        wait_for("fault off: the real speed again", fault_off, EVENT_TIMEOUT_S, plant)
        assert plant.stop() == 0, plant.stderr[-2000:]
        summary = plant.last_json()
    finally:
        plant.stop()
        dump.stop()
    events = [(event["event"], event["reason"]) for event in summary["fault_events"]]
    assert events == [("start", f"bench FaultId {FAULT_ID} on"), ("end", f"bench FaultId {FAULT_ID} off")]
    assert summary["bench"]["fault_triggers"] == 2
    assert summary["bus"]["interface"] == "socketcan"
    assert summary["problems"]["hook_errors"] == {}
