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

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

import can
import pytest

from hil_plant.bus.dbc import e2e_data_id, load_dbc
from hil_plant.bus.e2e import e2e_crc

pytestmark = pytest.mark.vcan

REPO_ROOT = Path(__file__).resolve().parents[2]
CHANNEL = "vcan0"
READY_TIMEOUT_S = 600.0  # the plant's first start in the guest compiles its model
EVENT_TIMEOUT_S = 180.0
EXIT_TIMEOUT_S = 120.0
POLL_S = 1.0
FAULT_ID = 5
STUCK_SPEED_RAD_S = 12.5
HST_FEEDBACK_FAST = 0x180
PLANT_STATUS = 0x1A0
FAULT_TRIGGER = 0x201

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


def require_tool(name: str) -> str:
    path = shutil.which(name)
    if path is None:
        pytest.skip(f"{name} not found: install can-utils (tools/install_vm_deps.sh)")
    return path


def wait_for(
    what: str, condition: Callable[[], bool], timeout_s: float, process: subprocess.Popen[bytes]
) -> None:
    """Poll ``condition`` until it holds; fail after ``timeout_s`` or when the plant died."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        if process.poll() is not None:
            pytest.fail(f"{what}: the plant exited with {process.returncode}")
        if time.monotonic() > deadline:
            pytest.fail(f"{what}: not within {timeout_s:.0f} s")
        time.sleep(POLL_S)  # a polling interval, not a wait for time to pass


def fault_trigger_frame(on: bool, value: float, counter: int) -> str:
    """``cansend`` text of a FaultTrigger frame with a valid E2E CRC and alive counter."""
    message = load_dbc().message("FaultTrigger")
    raw = {"Crc": 0, "AliveCounter": counter, "FaultOn": int(on), "FaultId": FAULT_ID, "FaultValue": value}
    payload = bytearray(message.encode(raw, scaling=False, strict=False))
    payload[0] = e2e_crc(payload, 0, e2e_data_id(message))
    return f"{FAULT_TRIGGER:03X}#{payload.hex().upper()}"


def read_frames(path: Path, since: int, max_bytes: int = 40_000) -> list[can.Message]:
    """Frames of the complete candump -L lines written after byte ``since``, the newest
    ``max_bytes`` of them at most (the dump grows by tens of kB per second)."""
    try:
        with open(path, "rb") as handle:
            size = handle.seek(0, os.SEEK_END)
            start = max(since, size - max_bytes)
            handle.seek(start)
            text = handle.read().decode(errors="replace")
    except FileNotFoundError:
        return []
    if start > since:
        text = text[text.find("\n") + 1 :]  # the first line may be cut
    text = text[: text.rfind("\n") + 1]  # and so may the last (candump is still writing)
    complete = path.with_name("complete.log")
    complete.write_text(text)
    with can.LogReader(complete) as reader:
        return list(reader)


def latest(frames: list[can.Message], frame_id: int) -> dict[str, Any] | None:
    for frame in reversed(frames):
        if frame.arbitration_id == frame_id:
            decoded = load_dbc().database.decode_message(frame_id, bytes(frame.data), decode_choices=False)
            assert isinstance(decoded, dict)
            return decoded
    return None


class Child:
    """A child process with its output in files (closed by ``stop``)."""

    def __init__(self, command: list[str], folder: Path, name: str, env: dict[str, str]) -> None:
        self.stdout_path = folder / f"{name}.out"
        self.stderr_path = folder / f"{name}.err"
        self._out: IO[bytes] = open(self.stdout_path, "wb")  # noqa: SIM115 (closed by stop)
        self._err: IO[bytes] = open(self.stderr_path, "wb")  # noqa: SIM115
        self.popen = subprocess.Popen(command, cwd=REPO_ROOT, stdout=self._out, stderr=self._err, env=env)

    def stop(self, sig: int = signal.SIGTERM) -> int:
        if self.popen.poll() is None:
            self.popen.send_signal(sig)
        try:
            code = self.popen.wait(timeout=EXIT_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            self.popen.kill()
            code = self.popen.wait(timeout=EXIT_TIMEOUT_S)
        self._out.close()
        self._err.close()
        return code


def test_a_fault_trigger_from_cansend_switches_a_fault_in_the_running_plant(tmp_path: Path) -> None:
    cansend = require_tool("cansend")
    candump = require_tool("candump")
    script = tmp_path / "bench_fault.yaml"
    script.write_text(SCRIPT)
    env = dict(os.environ)
    env.setdefault("NUMBA_CACHE_DIR", str(tmp_path / "numba_cache"))  # the VM runner warms one for us
    env["PYTHONDONTWRITEBYTECODE"] = "1"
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
            return latest(read_frames(dump_path, 0), PLANT_STATUS)

        wait_for("plant up", lambda: status() is not None, READY_TIMEOUT_S, plant.popen)
        before = status()
        assert before is not None and before["ActiveFaults"] == 0

        mark = dump_path.stat().st_size
        subprocess.run(
            [cansend, CHANNEL, fault_trigger_frame(True, STUCK_SPEED_RAD_S, 0)], check=True, timeout=60
        )

        def fault_on() -> bool:
            frames = read_frames(dump_path, mark)
            state, fast = latest(frames, PLANT_STATUS), latest(frames, HST_FEEDBACK_FAST)
            return bool(
                state
                and fast
                and state["ActiveFaults"] == 1 << FAULT_ID
                and abs(fast["Speed"] - STUCK_SPEED_RAD_S) < 0.01
            )

        wait_for("fault on: stuck speed and ActiveFaults bit 5", fault_on, EVENT_TIMEOUT_S, plant.popen)

        mark = dump_path.stat().st_size
        subprocess.run([cansend, CHANNEL, fault_trigger_frame(False, 0.0, 1)], check=True, timeout=60)

        def fault_off() -> bool:
            frames = read_frames(dump_path, mark)
            state, fast = latest(frames, PLANT_STATUS), latest(frames, HST_FEEDBACK_FAST)
            # the open-loop motor runs at about 36 rad/s on the config's 3 mA
            return bool(state and fast and state["ActiveFaults"] == 0 and fast["Speed"] > 30.0)

        wait_for("fault off: the real speed again", fault_off, EVENT_TIMEOUT_S, plant.popen)
        assert plant.stop() == 0, plant.stderr_path.read_text()[-2000:]
        summary = json.loads(plant.stdout_path.read_text().strip().splitlines()[-1])
    finally:
        plant.stop()
        dump.stop()
    events = [(event["event"], event["reason"]) for event in summary["fault_events"]]
    assert events == [("start", f"bench FaultId {FAULT_ID} on"), ("end", f"bench FaultId {FAULT_ID} off")]
    assert summary["bench"]["fault_triggers"] == 2
    assert summary["bus"]["interface"] == "socketcan"
    assert summary["problems"]["hook_errors"] == {}
