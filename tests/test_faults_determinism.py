"""In simulated time the same script and seed give the same frame log, byte for byte (the loop
with the in-process reference controller, twice); another seed gives another one."""

from __future__ import annotations

import itertools
import json
import os
from pathlib import Path
from typing import Any

from test_faults_support import initial_state, plant_config

from hil_plant.cli import main
from hil_plant.faults import parse_fault_script
from hil_plant.runtime.loop import csv_header
from hil_plant.runtime.recorder import FRAMES_LOG, SIGNALS_CSV, RunRecorder
from hil_plant.runtime.rig import VirtualRig

ROOT = Path(__file__).resolve().parent.parent
_channels = itertools.count()

RANDOM_SCRIPT = [
    {"kind": "noise", "target": "speed_rad_s", "std": 0.5, "at_s": 0.05},
    {"kind": "drive_noise", "target": "valve_current_mA", "std": 0.1, "at_s": 0.1},
    {"kind": "drop", "target": "HstValveCmd", "probability": 0.2, "at_s": 0.15, "duration_s": 0.1},
    {"kind": "corrupt", "target": "HstFeedbackFast", "probability": 0.1, "bits": 3, "at_s": 0.2},
    {"kind": "dropout", "target": "p_motor_in_bar", "probability": 0.3, "at_s": 0.1},
    {
        "kind": "leakage",
        "target": "Ripl_Nsm5",
        "leakage_factor": 10,
        "when": "speed_rad_s > 48",
        "ramp_s": 0.05,
    },
]


def logged_run(folder: Path, seed: int) -> tuple[bytes, bytes, list[dict[str, object]]]:
    hooks = parse_fault_script({"seed": seed, "faults": RANDOM_SCRIPT}, plant_config(), "random.yaml")
    config = hooks.config  # the rig with the effects the script acts through (its leak)
    recorder = RunRecorder(folder, csv_header(config.model), channel="vcan0")
    with VirtualRig(config, hooks=hooks, recorder=recorder, initial_state=initial_state()) as rig:
        rig.run(0.4)
        summary = rig.close()
    events = summary["fault_events"]
    assert isinstance(events, list)
    return (folder / FRAMES_LOG).read_bytes(), (folder / SIGNALS_CSV).read_bytes(), events


def test_same_script_and_seed_give_the_same_frame_log_byte_for_byte(tmp_path: Path) -> None:
    frames_a, signals_a, events_a = logged_run(tmp_path / "a", seed=11)
    frames_b, signals_b, events_b = logged_run(tmp_path / "b", seed=11)
    assert frames_a == frames_b
    assert signals_a == signals_b
    assert events_a == events_b
    assert frames_a.count(b"\n") > 800
    frames_c, _, _ = logged_run(tmp_path / "c", seed=12)
    assert frames_c != frames_a  # the seed matters: noise, drops and flipped bits differ


def run_cli(log: Path, channel: str) -> dict[str, object]:
    status = main(
        [
            "run",
            "--interface",
            "virtual",
            "--channel",
            channel,
            "--simulated-time",
            "--duration",
            "2.5",
            "--faults",
            str(ROOT / "configs" / "faults" / "hst_combined.yaml"),
            "--log",
            str(log),
        ]
    )
    assert status == 0
    summary: dict[str, object] = json.loads((log / "summary.json").read_text())
    return summary


def test_hil_plant_run_with_a_script_gives_the_same_log_twice(tmp_path: Path) -> None:
    # One channel name for both: the frame log names it on every line.
    channel = f"hil_plant_faults_det_{os.getpid()}_{next(_channels)}"
    first = run_cli(tmp_path / "a", channel)
    second = run_cli(tmp_path / "b", channel)
    assert (tmp_path / "a" / FRAMES_LOG).read_bytes() == (tmp_path / "b" / FRAMES_LOG).read_bytes()
    assert first["fault_events"] == second["fault_events"]
    events: list[dict[str, Any]] = first["fault_events"]  # type: ignore[assignment]
    started = [event["id"] for event in events if event["event"] == "start"]
    assert started == ["speed_noise", "command_loss", "motor_leak", "supply_sag"]
