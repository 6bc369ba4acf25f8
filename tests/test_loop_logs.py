"""The run's log folder: frames.log reads back with can.LogReader (candump -L), signals.csv has the
canonical header and replays through simulate(), summary.json is the run's summary; a log that
cannot be written is counted and never stops the loop."""

from __future__ import annotations

import csv
import errno
import json
import os
from functools import cache
from pathlib import Path
from typing import Any

import can
import numpy as np
import pytest

from hil_plant.bus.dbc import load_dbc
from hil_plant.config import PlantConfig, load_config, resolve_config
from hil_plant.models.base import FloatArray
from hil_plant.runtime.loop import STATUS_COLUMNS, csv_header
from hil_plant.runtime.recorder import FRAMES_LOG, SIGNALS_CSV, SUMMARY_JSON, RunRecorder
from hil_plant.runtime.rig import VirtualRig
from hil_plant.solver.simulate import simulate, steady_state


@cache
def plant(name: str) -> tuple[PlantConfig, FloatArray]:
    config = load_config(resolve_config(name))
    x0 = steady_state(config.model, config.params, config.model.input_vector(config.initial_inputs))
    return config, x0


def logged_run(folder: Path, name: str = "hst", duration_s: float = 0.3) -> dict[str, object]:
    config, x0 = plant(name)
    recorder = RunRecorder(folder, csv_header(config.model), channel="vcan0")
    with VirtualRig(config, recorder=recorder, initial_state=x0) as rig:
        rig.send_bench("PlantControl", {"bench_command": 1}, at_s=0.05)
        rig.run(duration_s)
        summary = rig.close()
    return summary


def test_frame_log_reads_back_with_python_can(tmp_path: Path) -> None:
    summary = logged_run(tmp_path)
    with can.LogReader(tmp_path / FRAMES_LOG) as reader:
        frames = list(reader)
    bus = summary["bus"]
    assert isinstance(bus, dict)
    assert len(frames) == bus["rx_frames"] + bus["tx_frames"]
    assert all(frame.channel == "vcan0" for frame in frames)
    timestamps = [frame.timestamp for frame in frames]
    assert timestamps == sorted(timestamps)
    assert timestamps[-1] == pytest.approx(0.299, abs=1e-6)  # simulated time: s since the start
    received = [frame for frame in frames if frame.is_rx]
    assert len(received) == bus["rx_frames"]
    dbc = load_dbc()
    known_ids = {message.frame_id for message in dbc.messages}
    assert {frame.arbitration_id for frame in frames} <= known_ids
    # Every frame decodes with the DBC (cantools, the contract), E2E fields included.
    for frame in frames[:200]:
        dbc.database.decode_message(frame.arbitration_id, bytes(frame.data))
    # Lines are candump -L: "(seconds) channel ID#DATA" plus python-can's R/T direction flag.
    first = (tmp_path / FRAMES_LOG).read_text().splitlines()[0]
    stamp, channel, frame_text, direction = first.split()
    assert stamp.startswith("(") and stamp.endswith(")")
    assert channel == "vcan0" and "#" in frame_text and direction in ("R", "T")


@pytest.mark.parametrize("name", ["hst", "cylinder", "mts_press"])
def test_signals_csv_has_the_canonical_header_and_replays_through_simulate(tmp_path: Path, name: str) -> None:
    logged_run(tmp_path, name)
    config, x0 = plant(name)
    model = config.model
    with open(tmp_path / SIGNALS_CSV, encoding="utf-8", newline="") as handle:
        rows = list(csv.reader(handle))
    header, body = rows[0], np.array(rows[1:], dtype=float)
    assert header == ["time_s", *model.input_names, *model.output_names, *STATUS_COLUMNS]
    assert body.shape == (300, len(header))
    np.testing.assert_allclose(body[:, 0], np.arange(300) * 1e-3, atol=1e-12)
    assert np.all(np.isfinite(body))
    inputs = body[:, 1 : 1 + model.n_inputs]
    readings = body[:, 1 + model.n_inputs : 1 + model.n_inputs + model.n_outputs]
    # Row k: the inputs the step applied from k * period and the readings at k * period, as
    # `hil-plant simulate` writes them: the batch solver gives the readings back.
    result = simulate(
        model, config.params, inputs, x0=x0, frame_s=config.solver.frame_s, substeps=config.solver.substeps
    )
    scale = np.maximum(np.ptp(readings, axis=0), 1e-3)
    np.testing.assert_array_less(np.abs(result.readings[:300] - readings) / scale, 1e-6)


def test_summary_json_is_the_run_summary(tmp_path: Path) -> None:
    summary = logged_run(tmp_path)
    written = json.loads((tmp_path / SUMMARY_JSON).read_text())
    assert written["frames"] == summary["frames"] == 300
    assert written["state"] == "Running"
    assert written["log"]["rows"] == 300


def test_logs_are_flushed_while_the_run_goes_on(tmp_path: Path) -> None:
    config, x0 = plant("hst")
    recorder = RunRecorder(tmp_path, csv_header(config.model), channel="vcan0", flush_interval_s=0.0)
    with VirtualRig(config, recorder=recorder, initial_state=x0) as rig:
        rig.run(0.05)
        # Still running, files still open: what is on disk is already complete up to now.
        assert (tmp_path / SIGNALS_CSV).read_text().count("\n") == 51
        assert (tmp_path / FRAMES_LOG).read_text().count("\n") == recorder.frames_logged


def test_a_log_that_cannot_be_written_is_counted_and_the_loop_runs_on(tmp_path: Path) -> None:
    config, x0 = plant("hst")
    recorder = RunRecorder(tmp_path, csv_header(config.model), channel="vcan0")
    with VirtualRig(config, recorder=recorder, initial_state=x0) as rig:
        rig.run(0.01)
        assert recorder._csv is not None
        recorder._csv.close()  # the disk went away under the run
        rig.run(0.1)
        summary = rig.close()
    assert summary["frames"] == 110
    assert summary["state"] == "Running"
    log = summary["log"]
    assert isinstance(log, dict)
    assert log["errors"] >= 1 and log["last_error"]


class FullDisk:
    """A file whose ``fail_at``-th write fails as a full disk does (ENOSPC); else the file itself."""

    def __init__(self, handle: Any, fail_at: int) -> None:
        self.handle = handle
        self.fail_at = fail_at
        self.writes = 0

    def write(self, text: str) -> int:
        self.writes += 1
        if self.writes >= self.fail_at:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return int(self.handle.write(text))

    def __getattr__(self, name: str) -> Any:
        return getattr(self.handle, name)


@pytest.mark.parametrize("fail_at", [1, 37, 120])
def test_a_disk_that_fills_mid_run_stops_the_log_once_and_keeps_what_was_written(
    tmp_path: Path, fail_at: int
) -> None:
    config, x0 = plant("hst")
    said: list[str] = []
    recorder = RunRecorder(
        tmp_path, csv_header(config.model), channel="vcan0", flush_interval_s=0.0, on_error=said.append
    )
    assert recorder._csv is not None
    recorder._csv = FullDisk(recorder._csv, fail_at)  # type: ignore[assignment]
    with VirtualRig(config, recorder=recorder, initial_state=x0) as rig:
        rig.send_bench("PlantControl", {"bench_command": 1}, at_s=0.01)
        rig.run(0.3)
        summary = rig.close()
    # the plant ran every frame and stayed where its commands put it
    assert summary["frames"] == 300
    assert summary["state"] == "Running"
    assert summary["problems"]["internal_errors"] == 0
    # said once, as it happened, and counted
    assert len(said) == 1 and "No space left on device" in said[0] and "recording stopped" in said[0]
    log = summary["log"]
    assert log["errors"] == 1 and log["rows"] == fail_at - 1
    # every row written before the disk filled is on disk, whole, and reads back
    with open(tmp_path / SIGNALS_CSV, encoding="utf-8", newline="") as handle:
        rows = list(csv.reader(handle))
    assert rows[0] == list(csv_header(config.model))
    assert len(rows) - 1 == fail_at - 1
    assert all(len(row) == len(rows[0]) for row in rows[1:])
    assert [float(row[0]) for row in rows[1:]] == pytest.approx([k * 1e-3 for k in range(fail_at - 1)])
    with can.LogReader(tmp_path / FRAMES_LOG) as reader:
        assert len(list(reader)) == log["frames_logged"]


def test_log_folder_that_cannot_be_created_is_an_input_error(tmp_path: Path) -> None:
    from hil_plant.errors import ConfigError

    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.raises(ConfigError):
        RunRecorder(blocker / "run", ("time_s",))
