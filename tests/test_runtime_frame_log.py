"""``hil-plant run --log DIR --log-format F`` and ``--frames FILE``: each format read back with
python-can's own reader, frame for frame against the candump log of the same (simulated, so
identical) run: ids, data, direction, count, and timestamps that never go back."""

from __future__ import annotations

import itertools
import os
from pathlib import Path

import can
import pytest

from hil_plant.cli import main
from hil_plant.runtime.frame_log import FRAME_LOG_FILES, frame_log_format

_numbers = itertools.count()

#: format -> python-can's reader class for it
READERS: dict[str, type] = {
    "candump": can.CanutilsLogReader,
    "blf": can.BLFReader,
    "asc": can.ASCReader,
    "mf4": can.MF4Reader,
    "csv": can.CSVReader,
}
DURATION_S = 0.2


def _run(capsys: pytest.CaptureFixture[str], *log_args: str) -> None:
    channel = f"hil_plant_frame_log_{os.getpid()}_{next(_numbers)}"
    argv = ["run", "--interface", "virtual", "--channel", channel, "--simulated-time"]
    status = main([*argv, "--duration", str(DURATION_S), "--json", *log_args])
    capsys.readouterr()
    assert status == 0


def _frames(path: Path, fmt: str) -> list[can.Message]:
    with READERS[fmt](path) as reader:
        return list(reader)


@pytest.fixture(scope="module")
def candump_frames(tmp_path_factory: pytest.TempPathFactory) -> list[can.Message]:
    folder = tmp_path_factory.mktemp("candump")
    channel = f"hil_plant_frame_log_{os.getpid()}_ref"
    argv = ["run", "--interface", "virtual", "--channel", channel, "--simulated-time"]
    assert main([*argv, "--duration", str(DURATION_S), "--json", "--log", str(folder)]) == 0
    frames = _frames(folder / "frames.log", "candump")
    # 1 kHz for 0.2 s: the controller's valve command in, the plant's feedback out
    assert len(frames) > 200
    return frames


def _check_same_frames(ours: list[can.Message], reference: list[can.Message], fmt: str) -> None:
    assert len(ours) == len(reference)
    assert [m.arbitration_id for m in ours] == [m.arbitration_id for m in reference]
    assert [bytes(m.data) for m in ours] == [bytes(m.data) for m in reference]
    stamps = [m.timestamp for m in ours]
    assert all(b >= a for a, b in itertools.pairwise(stamps)), "timestamps go back"
    # simulated time: the span of the log is the run's (to the formats' resolution, BLF's 10 us)
    span_s = stamps[-1] - stamps[0]
    assert span_s == pytest.approx(reference[-1].timestamp - reference[0].timestamp, abs=2e-5)
    if fmt in ("blf", "asc", "candump"):
        # these carry the direction; CSV and python-can's MF4 writer keep none of it
        assert [m.is_rx for m in ours] == [m.is_rx for m in reference]


@pytest.mark.parametrize("fmt", sorted(FRAME_LOG_FILES))
def test_log_format_reads_back(
    fmt: str, tmp_path: Path, capsys: pytest.CaptureFixture[str], candump_frames: list[can.Message]
) -> None:
    if fmt == "mf4":
        pytest.importorskip("asammdf", reason="MF4 needs the mf4 extra (asammdf)")
    _run(capsys, "--log", str(tmp_path), "--log-format", fmt)
    path = tmp_path / FRAME_LOG_FILES[fmt]
    assert not (tmp_path / "frames.log").exists() or fmt == "candump"
    assert (tmp_path / "signals.csv").stat().st_size > 0
    _check_same_frames(_frames(path, fmt), candump_frames, fmt)


@pytest.mark.parametrize("suffix", [".blf", ".asc", ".log", ".csv"])
def test_frames_file_extension_chooses(
    suffix: str, tmp_path: Path, capsys: pytest.CaptureFixture[str], candump_frames: list[can.Message]
) -> None:
    path = tmp_path / "sub" / f"bench{suffix}"
    _run(capsys, "--frames", str(path))
    fmt = frame_log_format(path)
    _check_same_frames(_frames(path, fmt), candump_frames, fmt)
    # without --log only the frame log is written
    assert sorted(p.name for p in path.parent.iterdir()) == [path.name]


def test_bad_frame_log_options(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["run", "--simulated-time", "--duration", "0.01"]
    assert main([*argv, "--frames", str(tmp_path / "x.txt")]) == 2
    assert "error: " in capsys.readouterr().err
    assert main([*argv, "--log-format", "blf"]) == 2
    assert "give --log DIR too" in capsys.readouterr().err
    assert main([*argv, "--frames", str(tmp_path / "x.blf"), "--log-format", "asc"]) == 2
    assert "one of the two" in capsys.readouterr().err


def test_accept_writes_its_frame_log_in_the_format_asked(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plan = tmp_path / "short.yaml"
    plan.write_text(
        "name: short\nconfig: hst\nsignal: speed_rad_s\ninitial: {setpoint: 50.0}\nsettle_s: 0.2\n"
        "steps:\n  - {name: step, duration_s: 0.3, setpoint: 60.0, criteria: {rise_time_s: 0.2}}\n"
    )
    log = tmp_path / "log"
    argv = ["accept", str(plan), "--controller", "reference", "--quiet", "--log", str(log)]
    assert main([*argv, "--log-format", "blf"]) == 0
    assert capsys.readouterr().out == "short: PASS: 1 of 1 criteria passed\n"
    frames = _frames(log / "frames.blf", "blf")
    assert len(frames) > 500 and not (log / "frames.log").exists()
    assert {m.arbitration_id for m in frames} >= {0x100, 0x180, 0x1A0}  # command, feedback, status
    assert all(b.timestamp >= a.timestamp for a, b in itertools.pairwise(frames))
