"""The plant loop on a real kernel SocketCAN ``vcan0``, against independent processes.

The plant (``python -m hil_plant.cli run --interface socketcan --channel vcan0``) and the
reference controller (``tools/reference_controller.py``) run as separate processes, and can-utils'
``candump``/``cansend`` are the independent peers. What is shown:

- the closed loop reaches its speed setpoint (the plant's signals CSV and summary);
- ``candump -L vcan0`` captures the traffic and every captured frame decodes with the DBC through
  cantools, with a correct E2E CRC;
- killing the controller drives the plant to its safe state, seen in the PlantStatus frames on the
  bus and in the plant's summary;
- a valve command hand-built for ``cansend`` (CRC from ``hil_plant.bus.e2e``) is applied, after
  ``cangen``'s babble on an ID the plant does not receive, which the kernel filters out.

These run inside an emulated VM where Python is several times slower: they check function, never
timing. The plant runs at 50 Hz (``--rate-hz``): under QEMU's software emulation a model step costs
milliseconds, so the 1 kHz default cannot keep real time there, and the controller runs with
gentler gains (``--kp``/``--ki``) that tolerate the guest's delays. The plant's RX timeout is
widened (``--rx-timeout-cycles``) because the guest's scheduling stalls would otherwise trip the
3 ms default now and then. Nothing waits a fixed time: every wait polls a file or a process with a
generous time-out.
"""

from __future__ import annotations

import csv
import io
import shutil
import signal
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import can
import pytest

from hil_plant.bus.dbc import e2e_data_id, load_dbc
from hil_plant.bus.e2e import e2e_crc

from .children import (
    CHANNEL,
    EXIT_TIMEOUT_S,
    REPO_ROOT,
    Child,
    candump_frames,
    child_env,
    read_tail,
    require_tool,
    wait_for,
)

pytestmark = pytest.mark.vcan

# Generous bounds for a software-emulated guest: the plant's first start compiles its model.
READY_TIMEOUT_S = 600.0
SETTLE_TIMEOUT_S = 360.0
EVENT_TIMEOUT_S = 120.0
SPEED_SETPOINT_RAD_S = 50.0
PLANT_RATE_HZ = 50
# Gentler than the tuned 0.2 / 4: the guest's loops run late by tens of milliseconds, and a loop
# with that much delay needs a slower controller to stay calm (function, not performance).
GUEST_GAINS = ("--kp", "0.1", "--ki", "1.0")
# Consecutive rows of the plant's CSV (one per frame it ran: 1 s at 50 Hz) near the setpoint.
SETTLED_ROWS = 50
SETTLED_BAND_RAD_S = 1.5
HST_FEEDBACK_FAST = 0x180
PLANT_STATUS = 0x1A0
PLANT_STATE_RUNNING = 1
PLANT_STATE_SAFE = 3


def plant_command(log_dir: Path, *extra: str) -> list[str]:
    # 50 Hz: under QEMU's software emulation a model step costs milliseconds and a whole frame
    # several, so the guest cannot run the 1 kHz default in real time; at 50 Hz it can, and the
    # function is the same (commands still come every 1 ms, the newest one wins).
    return [
        sys.executable, "-m", "hil_plant.cli", "run", "hst", "--json",
        "--interface", "socketcan", "--channel", CHANNEL, "--rate-hz", str(PLANT_RATE_HZ),
        "--no-controller", "--duration", "0", "--log", str(log_dir), *extra,
    ]  # fmt: skip


def controller_command() -> list[str]:
    return [
        sys.executable, str(REPO_ROOT / "tools" / "reference_controller.py"),
        "--plant", "hst", "--interface", "socketcan", "--channel", CHANNEL,
        "--setpoint", str(SPEED_SETPOINT_RAD_S), *GUEST_GAINS,
    ]  # fmt: skip


def csv_rows(path: Path, max_bytes: int = 16_000) -> list[dict[str, float]]:
    """The last complete rows of a signals CSV that is still being written."""
    try:
        with open(path, encoding="utf-8") as handle:
            header = handle.readline()
    except FileNotFoundError:
        return []
    if not header.endswith("\n"):
        return []
    body = read_tail(path, max_bytes)
    if body.startswith(header):
        body = body[len(header) :]
    rows = csv.DictReader(io.StringIO(header + body))
    return [{key: float(value) for key, value in row.items()} for row in rows]


def decode(frame: can.Message) -> dict[str, Any]:
    decoded = load_dbc().database.decode_message(
        frame.arbitration_id, bytes(frame.data), decode_choices=False
    )
    return cast(dict[str, Any], decoded)


def report_processes(processes: dict[str, Child | None], signals_csv: Path) -> None:
    """Print the tail of each process's output and the last signal rows to stderr."""
    for name, process in processes.items():
        if process is None:
            continue
        for path, text in ((process.stdout_path, process.stdout), (process.stderr_path, process.stderr)):
            sys.stderr.write(f"--- {name} {path.name} (last 3000 characters)\n{text[-3000:]}\n")
    keys = ("time_s", "valve_current_mA", "speed_rad_s", "plant_state", "rx_timeout", "overrun_count")
    for row in csv_rows(signals_csv)[-10:]:
        sys.stderr.write(" ".join(f"{key}={row.get(key)}" for key in keys) + "\n")


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("numba_cache")


@dataclass
class ClosedLoopRun:
    plant_summary: dict[str, Any]
    settled_rows: list[dict[str, float]]
    frames: list[can.Message]
    safe_status: dict[str, Any]


@pytest.fixture(scope="module")
def closed_loop(tmp_path_factory: pytest.TempPathFactory, cache_dir: Path) -> Iterator[ClosedLoopRun]:
    """Plant and controller processes on vcan0, candump beside them; then the controller dies."""
    candump = require_tool("candump")
    folder = tmp_path_factory.mktemp("closed_loop")
    env = child_env(cache_dir)
    candump_log = folder / "candump.log"
    dump = Child([candump, "-L", CHANNEL], folder, "candump", env)
    dump_out = dump.stdout_path
    plant = Child(plant_command(folder / "plant", "--rx-timeout-cycles", "1000"), folder, "plant", env)
    # Started together, so that their starts overlap (most of a minute each in the emulated guest):
    # the controller idles until the plant's feedback arrives.
    controller = Child(controller_command(), folder, "controller", env)
    try:
        signals_csv = folder / "plant" / "signals.csv"
        wait_for("plant up", lambda: len(csv_rows(signals_csv)) > 10, READY_TIMEOUT_S, plant)

        def settled() -> bool:
            rows = csv_rows(signals_csv)[-SETTLED_ROWS:]
            return len(rows) == SETTLED_ROWS and all(
                abs(row["speed_rad_s"] - SPEED_SETPOINT_RAD_S) < SETTLED_BAND_RAD_S
                and row["plant_state"] == PLANT_STATE_RUNNING
                for row in rows
            )

        wait_for("closed loop settled", settled, SETTLE_TIMEOUT_S, plant, controller)
        settled_rows = csv_rows(signals_csv)[-SETTLED_ROWS:]
        # The controller dies without a word: no more valve commands.
        controller.stop(signal.SIGKILL)
        safe_status: dict[str, Any] = {}

        def plant_says_safe() -> bool:
            for frame in reversed(candump_frames(dump_out, max_bytes=20_000)):
                if frame.arbitration_id == PLANT_STATUS:
                    status = decode(frame)
                    if status["State"] == PLANT_STATE_SAFE:
                        safe_status.update(status)
                        return True
                    return False
            return False

        wait_for("PlantStatus says Safe", plant_says_safe, EVENT_TIMEOUT_S, plant)
        assert plant.stop() == 0, plant.stderr[-2000:]
        plant_summary = plant.last_json()
    finally:
        controller.stop(signal.SIGKILL)
        plant.stop()
        dump.stop()
        # Shown by pytest when the scenario fails: what each process said, and where the plant was.
        report_processes({"plant": plant, "controller": controller}, folder / "plant" / "signals.csv")
    shutil.copy(dump_out, candump_log)
    yield ClosedLoopRun(
        plant_summary=plant_summary,
        settled_rows=settled_rows,
        frames=candump_frames(candump_log),
        safe_status=safe_status,
    )


def test_closed_loop_over_vcan_reaches_the_speed_setpoint(closed_loop: ClosedLoopRun) -> None:
    rows = closed_loop.settled_rows
    speeds = [row["speed_rad_s"] for row in rows]
    assert min(speeds) > SPEED_SETPOINT_RAD_S - SETTLED_BAND_RAD_S
    assert max(speeds) < SPEED_SETPOINT_RAD_S + SETTLED_BAND_RAD_S
    # The plant applied what the controller sent: a valve current near the 4.2 mA of 50 rad/s.
    assert 3.5 < rows[-1]["valve_current_mA"] < 5.0
    summary = closed_loop.plant_summary
    codec = summary["bus"]["codec"]
    assert codec["accepted"] > 100
    assert summary["bus"]["interface"] == "socketcan"
    assert summary["run"]["stopped_early"] is True  # SIGTERM, cleanly, with logs flushed


def test_candump_capture_decodes_with_the_dbc(closed_loop: ClosedLoopRun) -> None:
    frames = closed_loop.frames
    assert len(frames) > 500
    dbc = load_dbc()
    ids = {frame.arbitration_id for frame in frames}
    # Both directions: the controller's valve command and the plant's feedback and status.
    assert {0x100, HST_FEEDBACK_FAST, 0x190, 0x191, PLANT_STATUS} <= ids
    for frame in frames:
        message = dbc.database.get_message_by_frame_id(frame.arbitration_id)
        decoded = dbc.database.decode_message(frame.arbitration_id, bytes(frame.data))
        assert set(decoded) == {signal.name for signal in message.signals}
        assert frame.data[0] == e2e_crc(bytes(frame.data), 0, e2e_data_id(message)), message.name


def test_killing_the_controller_drives_the_plant_to_its_safe_state(closed_loop: ClosedLoopRun) -> None:
    status = closed_loop.safe_status
    assert status["State"] == PLANT_STATE_SAFE
    assert status["RxTimeout"] == 1
    summary = closed_loop.plant_summary
    assert summary["state"] == "Safe"
    assert summary["supervision"]["rx_timeouts"] >= 1
    assert summary["supervision"]["rx_timeout_now"] is True
    assert summary["final"]["commands"]["valve_current_mA"] == 0.0


def valve_command_payload(current_mA: float, counter: int) -> bytes:
    """HstValveCmd by hand: byte 0 CRC, bits 8..11 alive counter, bits 16..31 current (0.001 mA)."""
    message = load_dbc().message("HstValveCmd")
    payload = bytearray(8)
    payload[1] = counter & 0x0F
    payload[2:4] = round(current_mA / 0.001).to_bytes(2, "little", signed=True)
    payload[0] = e2e_crc(payload, 0, e2e_data_id(message))
    return bytes(payload)


@dataclass
class HandCommandRun:
    summary: dict[str, Any]
    rows_at_8mA: list[dict[str, float]]  # the signal rows with the hand-sent command applied


@pytest.fixture(scope="module")
def hand_command(tmp_path_factory: pytest.TempPathFactory, cache_dir: Path) -> Iterator[HandCommandRun]:
    """One plant (a process start costs most of a minute in the emulated guest): cangen babbles
    500 frames on an ID the plant does not receive, then one valve command from cansend."""
    cangen = require_tool("cangen")
    cansend = require_tool("cansend")
    folder = tmp_path_factory.mktemp("hand_command")
    env = child_env(cache_dir)
    # A timeout far beyond the test: the one command must hold.
    plant = Child(plant_command(folder / "plant", "--rx-timeout-cycles", "1000000"), folder, "plant", env)
    signals_csv = folder / "plant" / "signals.csv"
    try:
        wait_for("plant up", lambda: len(csv_rows(signals_csv)) > 10, READY_TIMEOUT_S, plant)
        subprocess.run(
            [cangen, CHANNEL, "-I", "600", "-L", "8", "-g", "1", "-n", "500"],
            check=True,
            timeout=EXIT_TIMEOUT_S,
        )
        payload = valve_command_payload(8.0, counter=0)
        subprocess.run([cansend, CHANNEL, f"100#{payload.hex().upper()}"], check=True, timeout=EXIT_TIMEOUT_S)

        def rows_at_8mA() -> list[dict[str, float]]:
            return [row for row in csv_rows(signals_csv) if row["valve_current_mA"] == 8.0]

        def applied_and_accelerating() -> bool:
            rows = rows_at_8mA()
            return len(rows) > 10 and rows[-1]["speed_rad_s"] > 60.0

        wait_for("8 mA applied", applied_and_accelerating, EVENT_TIMEOUT_S, plant)
        applied = rows_at_8mA()
        assert plant.stop() == 0
        summary = plant.last_json()
    finally:
        plant.stop()
        report_processes({"plant": plant}, signals_csv)
    yield HandCommandRun(summary, applied)


def test_valve_command_from_cansend_is_applied(hand_command: HandCommandRun) -> None:
    summary = hand_command.summary
    rows = hand_command.rows_at_8mA
    assert len(rows) > 10 and rows[-1]["speed_rad_s"] > 60.0
    assert summary["bus"]["codec"]["accepted"] == 1
    assert summary["final"]["commands"]["valve_current_mA"] == 8.0
    assert summary["state"] == "Running"


def test_babble_on_other_ids_is_filtered_in_the_kernel(hand_command: HandCommandRun) -> None:
    """bus.rx_filter: plant_ids (the default) on SocketCAN: cangen's 500 frames on an ID the plant
    does not receive never reach it (the kernel drops them: no unknown_id, one frame received), the
    interface's own counters show them, and the valve command on its ID still arrives."""
    bus = hand_command.summary["bus"]
    assert bus["rx_filter"]["mode"] == "plant_ids"
    assert bus["rx_filter"]["applied_in"] == "kernel"
    assert bus["codec"]["unknown_id"] == 0
    assert bus["codec"]["accepted"] == 1
    assert bus["rx_frames"] == 1
    interface = bus["rx_filter"]["interface"]
    assert interface is not None and interface["rx_packets"] >= 500
