"""Smoke tests of the real SocketCAN path that hil_plant's plant loop uses on ``vcan0``.

They check the ground the emulator stands on, with independent peers: two python-can ``socketcan``
buses, can-utils' ``cansend`` and ``candump``, and python-can's reader for candump's ``.log``
format (the format a recorded run's frame log may be kept in). Nothing here waits a fixed time:
every wait is on a frame or a line, with a time-out generous enough for a software-emulated guest.
"""

from __future__ import annotations

import queue
import subprocess
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import IO

import can
import pytest

from .children import CHANNEL, require_tool

pytestmark = pytest.mark.vcan

# Python in the emulated guest is several times slower than on the host: time-outs bound a failure,
# they never measure speed.
RECV_TIMEOUT_S = 10.0
TOOL_TIMEOUT_S = 30.0
READY_TIMEOUT_S = 60.0
PROBE_ID = 0x7FF
END_MARKER_ID = 0x7FE


@pytest.fixture
def bus_pair() -> Iterator[tuple[can.BusABC, can.BusABC]]:
    """Two independent python-can sockets on vcan0, as the plant and a controller would hold."""
    sender = can.Bus(interface="socketcan", channel=CHANNEL)
    receiver = can.Bus(interface="socketcan", channel=CHANNEL)
    try:
        yield sender, receiver
    finally:
        sender.shutdown()
        receiver.shutdown()


def frame(index: int) -> can.Message:
    """Frame number ``index`` of a test sequence: standard and extended ids, every DLC 0..8."""
    dlc = index % 9
    extended = index % 3 == 0
    arbitration_id = (0x18FF0000 + index) if extended else (0x100 + index % 0x500)
    data = bytes((index + k) & 0xFF for k in range(dlc))
    return can.Message(arbitration_id=arbitration_id, is_extended_id=extended, data=data)


def assert_same_frame(received: can.Message, sent: can.Message) -> None:
    """Id, id format, frame type, DLC and payload agree (timestamps and channel aside)."""
    assert received.arbitration_id == sent.arbitration_id
    assert received.is_extended_id == sent.is_extended_id
    assert received.is_remote_frame == sent.is_remote_frame
    assert received.is_error_frame is False
    assert received.dlc == sent.dlc
    assert bytes(received.data) == bytes(sent.data)


def test_two_socketcan_buses_exchange_200_frames_in_order(
    bus_pair: tuple[can.BusABC, can.BusABC],
) -> None:
    sender, receiver = bus_pair
    sent = [frame(index) for index in range(200)]
    # Bursts, not one frame at a time, so that ordering across queued frames is tested, yet small
    # enough that the receiver's socket buffer never overflows while the guest is slow to read.
    burst = 20
    received: list[can.Message] = []
    for start in range(0, len(sent), burst):
        for message in sent[start : start + burst]:
            sender.send(message, timeout=RECV_TIMEOUT_S)
        for _ in range(burst):
            message_in = receiver.recv(timeout=RECV_TIMEOUT_S)
            assert message_in is not None, f"frame {len(received)} of 200 not received"
            received.append(message_in)
    assert len(received) == len(sent)
    for got, want in zip(received, sent, strict=True):
        assert_same_frame(got, want)
        assert got.channel == CHANNEL
    timestamps = [message.timestamp for message in received]
    assert timestamps == sorted(timestamps)
    # Nothing extra behind the 200.
    assert receiver.recv(timeout=0.0) is None

    # And the other way: the receiving socket can answer.
    reply = can.Message(arbitration_id=0x321, is_extended_id=False, data=b"\x01\x02")
    receiver.send(reply, timeout=RECV_TIMEOUT_S)
    reply_in = sender.recv(timeout=RECV_TIMEOUT_S)
    assert reply_in is not None
    assert_same_frame(reply_in, reply)


def test_cansend_frame_reaches_python_can() -> None:
    cansend = require_tool("cansend")
    bus = can.Bus(
        interface="socketcan",
        channel=CHANNEL,
        can_filters=[{"can_id": 0x123, "can_mask": 0x7FF, "extended": False}],
    )
    try:
        subprocess.run([cansend, CHANNEL, "123#DEADBEEF"], check=True, timeout=TOOL_TIMEOUT_S)
        message = bus.recv(timeout=RECV_TIMEOUT_S)
    finally:
        bus.shutdown()
    assert message is not None, "frame from cansend not received"
    assert message.arbitration_id == 0x123
    assert message.is_extended_id is False
    assert message.is_remote_frame is False
    assert message.dlc == 4
    assert bytes(message.data) == bytes.fromhex("DEADBEEF")


class LineReader:
    """Collects a subprocess's stdout lines on a thread, so a test can wait on them with a limit."""

    def __init__(self, stream: IO[str]) -> None:
        self.lines: queue.Queue[str | None] = queue.Queue()
        self._thread = threading.Thread(target=self._pump, args=(stream,), daemon=True)
        self._thread.start()

    def _pump(self, stream: IO[str]) -> None:
        for line in stream:
            self.lines.put(line)
        self.lines.put(None)

    def next_line(self, timeout_s: float) -> str | None:
        """The next line, or None at end of stream or when none came within ``timeout_s``."""
        try:
            return self.lines.get(timeout=timeout_s)
        except queue.Empty:
            return None

    def join(self, timeout_s: float) -> None:
        self._thread.join(timeout=timeout_s)


def line_can_id(line: str) -> int | None:
    """The CAN id of one ``candump -L`` line ``(ts) vcan0 123#DEADBEEF``, if it is one."""
    fields = line.split()
    if len(fields) < 3 or "#" not in fields[2]:
        return None
    return int(fields[2].split("#", 1)[0], 16)


def test_candump_log_of_python_can_frames_reads_back_identically(
    bus_pair: tuple[can.BusABC, can.BusABC], tmp_path: Path
) -> None:
    candump = require_tool("candump")
    sender, _ = bus_pair
    sent = [frame(index) for index in range(60)]
    sent.append(can.Message(arbitration_id=0x555, is_extended_id=False, is_remote_frame=True))
    sent.append(can.Message(arbitration_id=0x1ABCDE, is_extended_id=True, data=b""))

    process = subprocess.Popen(
        [candump, "-L", CHANNEL],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        bufsize=1,
    )
    assert process.stdout is not None
    reader = LineReader(process.stdout)
    captured: list[str] = []
    try:
        # candump is ready once it prints a frame: send probes until one comes back.
        ready = False
        for _ in range(int(READY_TIMEOUT_S / 0.5)):
            sender.send(can.Message(arbitration_id=PROBE_ID, is_extended_id=False, data=b"\x00"))
            line = reader.next_line(timeout_s=0.5)
            if line is None and process.poll() is not None:
                break
            if line is not None and line_can_id(line) == PROBE_ID:
                ready = True
                captured.append(line)
                break
        assert ready, f"candump printed no probe frame (exit status {process.poll()})"

        for message in sent:
            sender.send(message, timeout=RECV_TIMEOUT_S)
        sender.send(can.Message(arbitration_id=END_MARKER_ID, is_extended_id=False, data=b"\xff"))
        # candump prints in arrival order: once the end marker is out, every frame before it is too.
        while True:
            line = reader.next_line(timeout_s=RECV_TIMEOUT_S)
            assert line is not None, "candump stopped printing before the end marker"
            captured.append(line)
            if line_can_id(line) == END_MARKER_ID:
                break
    finally:
        process.terminate()
        try:
            process.wait(timeout=TOOL_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout=TOOL_TIMEOUT_S)
        reader.join(timeout_s=TOOL_TIMEOUT_S)

    log_path = tmp_path / "candump.log"
    log_path.write_text("".join(captured))
    with can.LogReader(log_path) as log:
        read_back = list(log)
    assert all(message.channel == CHANNEL for message in read_back)
    frames = [m for m in read_back if m.arbitration_id not in (PROBE_ID, END_MARKER_ID)]
    assert len(frames) == len(sent)
    for got, want in zip(frames, sent, strict=True):
        assert_same_frame(got, want)
    timestamps = [message.timestamp for message in read_back]
    assert timestamps == sorted(timestamps)
    # The generic reader picks the candump format by suffix: same messages as the explicit one.
    with can.CanutilsLogReader(log_path) as explicit:
        assert [str(m) for m in read_back] == [str(m) for m in explicit]
