"""What a person sees by default (``hil_plant.subcommands.human``): a short summary on stdout, each
warning that matters on a line of its own on stderr, and the JSON line only with ``--json``."""

from __future__ import annotations

import copy
import itertools
import json
import os
from pathlib import Path
from typing import Any

import pytest

from hil_plant.cli import main
from hil_plant.subcommands.human import OVERRUN_WARN_FRACTION, run_warnings

ROOT = Path(__file__).resolve().parents[1]
COMBINED = ROOT / "configs" / "faults" / "hst_combined.yaml"
_numbers = itertools.count()


def _run_args(*extra: str) -> list[str]:
    channel = f"hil_plant_human_{os.getpid()}_{next(_numbers)}"
    return ["run", "--channel", channel, "--simulated-time", "--duration", "2.5", *extra]


@pytest.fixture(scope="module")
def combined_summary(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    log = tmp_path_factory.mktemp("combined")
    assert main(_run_args("--faults", str(COMBINED), "--log", str(log))) == 0
    summary: dict[str, Any] = json.loads((log / "summary.json").read_text())
    return summary


def test_run_prints_a_human_summary_and_warnings(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(_run_args("--faults", str(COMBINED), "--log", str(tmp_path))) == 0
    captured = capsys.readouterr()
    out = captured.out
    with pytest.raises(json.JSONDecodeError):
        json.loads(out.strip().splitlines()[-1])
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert out.startswith(f"hst: {summary['frames']} frames, 2.500 s of plant time at 1000 Hz\n")
    assert "  overruns: 0, skipped frames: 0\n" in out
    assert f"  final state: {summary['state']}" in out
    # every fault event with its plant time, where the logs are
    for event in summary["fault_events"]:
        assert f"t {event['t_s']:8.3f} s  {event['event']:<9} {event['id']}" in out
    assert f"  logs: {tmp_path}, {tmp_path / 'frames.log'}" in out
    # the combined script drops and corrupts command frames: the codec rejects some, said on stderr
    rejected = summary["bus"]["codec"]["rejected"]
    assert rejected > 0
    warnings = [line for line in captured.err.splitlines() if line.startswith("warning: codec:")]
    assert warnings == [line for line in warnings if f"{rejected} received frames rejected" in line]
    assert len(warnings) == 1


def test_run_json_is_the_machine_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(_run_args("--json", "--log", str(tmp_path))) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 1
    printed = json.loads(lines[0])
    assert printed == json.loads((tmp_path / "summary.json").read_text())


def test_overrun_warning_above_a_tenth_of_a_percent(combined_summary: dict[str, Any]) -> None:
    frames = combined_summary["frames"]
    summary = copy.deepcopy(combined_summary)
    limit = int(frames * OVERRUN_WARN_FRACTION)
    summary["timing"]["overruns"] = limit
    assert not [w for w in run_warnings(summary) if "overruns" in w]
    summary["timing"]["overruns"] = limit + 1
    (warning,) = [w for w in run_warnings(summary) if "overruns" in w]
    assert f"{limit + 1} overruns in {frames} frames" in warning
    summary["timing"]["skipped_frames"] = 7
    assert "timing: 7 frames skipped (the loop fell behind and dropped them)" in run_warnings(summary)
    summary["bus"]["codec"]["saturations"]["p_motor_in_bar"] = 12
    assert any("saturated" in w and "p_motor_in_bar 12x" in w for w in run_warnings(summary))


def test_simulate_human_and_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run.csv"
    argv = ["simulate", "hst", "--duration", "0.2", "--out", str(out)]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert text.startswith("hst: 200 frames, 0.2 s simulated in ")
    assert f"  written: {out}\n" in text
    assert main([*argv, "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["frames"] == 200 and summary["out"] == str(out)


def test_accept_says_the_loops_warnings(capsys: pytest.CaptureFixture[str]) -> None:
    # the fault plan corrupts a command frame and the motor outlet spikes past its DBC range
    plan = ROOT / "configs" / "acceptance" / "hst_faults.yaml"
    assert main(["accept", str(plan), "--controller", "reference", "--quiet"]) == 0
    captured = capsys.readouterr()
    assert captured.out.startswith("hst_faults: PASS: ")
    warnings = captured.err.splitlines()
    assert any(
        w.startswith("warning: codec: signals saturated at their DBC range: p_motor_out_bar ")
        for w in warnings
    )
    assert any(w.startswith("warning: codec: ") and "received frames rejected" in w for w in warnings)


def test_rx_timeouts_are_a_warning_even_when_the_run_ends_running(combined_summary: dict[str, Any]) -> None:
    summary = copy.deepcopy(combined_summary)
    summary["supervision"].update(rx_timeouts=0, safe_entries=0)
    assert not [w for w in run_warnings(summary) if w.startswith("supervision:")]
    summary["supervision"].update(rx_timeouts=230, safe_entries=230)
    (warning,) = [w for w in run_warnings(summary) if w.startswith("supervision:")]
    assert warning.startswith("supervision: 230 RX timeouts, 230 entries into the safe state")
