"""Stopping a real ``hil-plant run`` at a random moment leaves logs that read back.

Each test starts ``hil-plant run hst --duration 0 --log DIR`` (virtual bus, wall clock, in-process
reference controller) as its own process, waits until the logs exist and have grown past a random
point (polling, with a time-out), then signals it:

- SIGINT / SIGTERM: the run stops cleanly: exit 0, frames.log ends with a complete line and every
  line reads back with ``can.LogReader``, signals.csv's last row is complete, summary.json is
  written and agrees with both files (frames_logged, rows).
- SIGKILL: nothing runs on the way out, so the files hold what the last periodic flush wrote
  (every 0.5 s): everything up to the last complete line reads back, and at least what had been
  seen flushed before the kill is there. summary.json is the one the run rewrote last (every
  second, ``"complete": false``): at most a second's frames behind the logs, never ahead of them.
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import can
import pytest

START_TIMEOUT_S = 60.0
STOP_TIMEOUT_S = 30.0


def _start(log_dir: Path) -> subprocess.Popen[bytes]:
    argv = [
        sys.executable,
        "-m",
        "hil_plant.cli",
        "run",
        "hst",
        "--json",
        "--duration",
        "0",
        "--log",
        str(log_dir),
    ]
    return subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def _wait_for_rows(proc: subprocess.Popen[bytes], csv_path: Path, min_bytes: int) -> int:
    """Poll until signals.csv holds more than ``min_bytes`` (flushed); its size then."""
    deadline = time.monotonic() + START_TIMEOUT_S
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise AssertionError(f"hil-plant run ended early: {proc.communicate()[1].decode()[-2000:]}")
        try:
            size = csv_path.stat().st_size
        except FileNotFoundError:
            size = 0
        if size > min_bytes:
            return size
        time.sleep(0.01)  # a poll interval, not a wait for time to pass
    proc.kill()
    raise AssertionError(f"{csv_path} did not grow past {min_bytes} bytes in {START_TIMEOUT_S} s")


def _complete_lines(path: Path) -> list[str]:
    text = path.read_text(encoding="utf-8")
    return text.split("\n")[:-1]  # whatever follows the last newline is an unflushed partial line


def _read_frames(lines: list[str], tmp_path: Path) -> list[can.Message]:
    copy = tmp_path / "complete_frames.log"
    copy.write_text("".join(line + "\n" for line in lines), encoding="utf-8")
    return list(can.LogReader(copy))


@pytest.mark.parametrize(
    ("stop_signal", "seed"),
    [(signal.SIGINT, 1), (signal.SIGTERM, 2), (signal.SIGTERM, 3), (signal.SIGINT, 4)],
)
def test_clean_stop_leaves_complete_logs(stop_signal: signal.Signals, seed: int, tmp_path: Path) -> None:
    log_dir = tmp_path / "log"
    proc = _start(log_dir)
    # Random point: after the first flush, anywhere in the next few flushes.
    _wait_for_rows(proc, log_dir / "signals.csv", random.Random(seed).randint(200, 60_000))
    proc.send_signal(stop_signal)
    stdout, stderr = proc.communicate(timeout=STOP_TIMEOUT_S)
    assert proc.returncode == 0, stderr.decode()[-2000:]
    assert "Traceback" not in stderr.decode()

    frames_text = (log_dir / "frames.log").read_text(encoding="utf-8")
    assert frames_text.endswith("\n")
    frame_lines = frames_text.splitlines()
    frames = _read_frames(frame_lines, tmp_path)
    assert len(frames) == len(frame_lines) > 0

    with open(log_dir / "signals.csv", encoding="utf-8", newline="") as handle:
        rows = list(csv.reader(handle))
    header, body = rows[0], rows[1:]
    assert body and all(len(row) == len(header) for row in body)
    assert all(float(value) == float(value) for value in body[-1][:1])  # time_s parses

    summary = json.loads((log_dir / "summary.json").read_text(encoding="utf-8"))
    assert summary["run"]["stopped_early"] is True
    assert summary["log"]["frames_logged"] == len(frames)
    assert summary["log"]["rows"] == len(body)
    assert summary["frames"] == len(body)
    assert json.loads(stdout.decode().strip().splitlines()[-1])["frames"] == summary["frames"]


@pytest.mark.parametrize("seed", [11, 12])
def test_sigkill_leaves_logs_readable_to_the_last_flush(seed: int, tmp_path: Path) -> None:
    log_dir = tmp_path / "log"
    csv_path = log_dir / "signals.csv"
    proc = _start(log_dir)
    first = _wait_for_rows(proc, csv_path, random.Random(seed).randint(200, 40_000))
    # Kill right after a periodic flush was seen: that flush's content must survive.
    seen = _wait_for_rows(proc, csv_path, first)
    seen_rows = len(_complete_lines(csv_path)) - 1
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=STOP_TIMEOUT_S)
    assert proc.returncode == -signal.SIGKILL
    assert csv_path.stat().st_size >= seen

    lines = _complete_lines(csv_path)
    rows = list(csv.reader(lines))
    assert all(len(row) == len(rows[0]) for row in rows[1:])
    assert len(rows) - 1 >= seen_rows > 0
    times = [float(row[0]) for row in rows[1:]]
    assert times == sorted(times)
    frames = _read_frames(_complete_lines(log_dir / "frames.log"), tmp_path)
    assert frames
    summary_path = log_dir / "summary.json"
    if not summary_path.exists():
        # the first is written a second of wall time after the logs open, and the plant's time
        # never runs ahead of the wall clock: a run killed before then has no summary yet
        assert times[-1] <= 1.5
        return
    summary = json.loads(summary_path.read_text(encoding="utf-8"))
    assert summary["complete"] is False
    # the summary was written right after a flush: the files hold every frame and row it counts,
    # and at most a second's more (the hst loop at 1 kHz: a second is 1000 rows)
    rate_hz = summary["rate_hz"]
    assert summary["log"]["rows"] <= len(rows) - 1 <= summary["log"]["rows"] + rate_hz * 1.5
    assert summary["frames"] == summary["log"]["rows"]
    assert summary["log"]["frames_logged"] <= len(frames)
    assert len(frames) - summary["log"]["frames_logged"] <= 3 * rate_hz * 1.5  # rx + tx, a few ids
    assert times[-1] - summary["frame_time_s"] <= 1.5


def test_sigkill_three_seconds_in_leaves_a_summary_at_most_a_second_old(tmp_path: Path) -> None:
    log_dir = tmp_path / "log"
    proc = _start(log_dir)
    summary_path = log_dir / "summary.json"
    deadline = time.monotonic() + START_TIMEOUT_S
    summary: dict[str, object] = {}
    # poll the summary the run rewrites until it says 3 s of frames have run
    while time.monotonic() < deadline and float(summary.get("frame_time_s", 0.0)) < 3.0:  # type: ignore[arg-type]
        if proc.poll() is not None:
            raise AssertionError(f"hil-plant run ended early: {proc.communicate()[1].decode()[-2000:]}")
        # not written yet, or whole: a rename never leaves half a file, so json never fails here
        with contextlib.suppress(FileNotFoundError):
            summary = json.loads(summary_path.read_text(encoding="utf-8"))
        time.sleep(0.01)  # a poll interval, not a wait for time to pass
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=STOP_TIMEOUT_S)
    summary = json.loads(summary_path.read_text(encoding="utf-8"))
    assert summary["complete"] is False
    rows = list(csv.reader(_complete_lines(log_dir / "signals.csv")))[1:]
    last_row_s = float(rows[-1][0])
    # the last summary is at most a second (and its flush) older than the last row on disk
    assert 0.0 <= last_row_s - summary["frame_time_s"] <= 1.5
    assert summary["frames"] == summary["log"]["rows"] <= len(rows)
