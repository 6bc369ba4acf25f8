"""RunRecorder writes frames.log byte for byte as python-can's CanutilsLogWriter would (its own
formatter for classic data frames, python-can's for the rest)."""

from __future__ import annotations

from pathlib import Path

import can
import pytest

from hil_plant.runtime.recorder import FRAMES_LOG, RunRecorder


def _frames() -> list[can.Message]:
    return [
        can.Message(timestamp=5.25, arbitration_id=0x123, is_extended_id=False, data=b"\x01\xab", is_rx=True),
        can.Message(
            timestamp=5.0, arbitration_id=0x1, is_extended_id=False, data=b"", is_rx=False
        ),  # earlier
        can.Message(
            timestamp=6.0, arbitration_id=0x1ABCDEF, is_extended_id=True, data=bytearray(8), is_rx=False
        ),
        can.Message(timestamp=6.5, arbitration_id=0x7FF, is_extended_id=False, is_remote_frame=True, dlc=2),
        can.Message(timestamp=7.0, is_error_frame=True, arbitration_id=0, data=b""),
        can.Message(
            timestamp=7.5,
            arbitration_id=0x10,
            is_extended_id=False,
            is_fd=True,
            bitrate_switch=True,
            data=bytes(range(12)),
        ),
        can.Message(timestamp=8.0, arbitration_id=0x11, is_extended_id=False, data=b"\xff" * 8),
        can.Message(timestamp=1234567890.123456789, arbitration_id=0x12, is_extended_id=False, data=b"\x00"),
    ]


@pytest.mark.parametrize("channel", ["vcan0", "can1", "3"])
@pytest.mark.parametrize("first_timestamp", [5.25, 0.0])
def test_frames_log_is_python_cans_format(tmp_path: Path, channel: str, first_timestamp: float) -> None:
    frames = _frames()
    frames[0].timestamp = first_timestamp
    recorder = RunRecorder(tmp_path / "ours", ("time_s",), channel=channel)
    recorder.frames(frames[:3])
    recorder.frames(frames[3:])
    recorder.close()
    reference = can.CanutilsLogWriter(tmp_path / "theirs.log", channel=channel)
    expected_frames = _frames()
    expected_frames[0].timestamp = first_timestamp
    for frame in expected_frames:
        frame.channel = channel
        reference.on_message_received(frame)
    reference.stop()
    ours = (tmp_path / "ours" / FRAMES_LOG).read_bytes()
    assert ours == (tmp_path / "theirs.log").read_bytes()
    assert recorder.frames_logged == len(frames)
    assert len(list(can.LogReader(tmp_path / "ours" / FRAMES_LOG))) == len(frames)
