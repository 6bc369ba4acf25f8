"""``hil-plant run`` and ``hil-plant bench`` through ``hil_plant.cli.main``: a simulated-time run on
the virtual bus with logs, the quick-start defaults, and bad arguments (exit 2, ``error:``)."""

from __future__ import annotations

import itertools
import json
import os
from pathlib import Path

import can
import pytest

from hil_plant.cli import main

_numbers = itertools.count()


def channel() -> str:
    """A virtual channel no other test uses (virtual buses are shared within the process)."""
    return f"hil_plant_cli_{os.getpid()}_{next(_numbers)}"


def last_json(out: str) -> dict[str, object]:
    return json.loads(out.strip().splitlines()[-1])


def test_run_simulated_time_with_logs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "run"
    status = main(
        [
            "run",
            "--json",
            "--interface",
            "virtual",
            "--channel",
            channel(),
            "--duration",
            "0.5",
            "--simulated-time",
            "--log",
            str(log),
        ]
    )
    out = capsys.readouterr().out
    assert status == 0
    summary = last_json(out)
    assert summary["state"] == "Running"
    assert summary["frames"] == 500
    assert summary["plant_time_s"] == pytest.approx(0.5)
    run = summary["run"]
    assert isinstance(run, dict)
    assert run["simulated_time"] is True and run["in_process_controller"] is True
    for name in ("frames.log", "signals.csv", "summary.json"):
        assert (log / name).stat().st_size > 0
    assert json.loads((log / "summary.json").read_text())["run"]["duration_s"] == 0.5
    with can.LogReader(log / "frames.log") as reader:
        assert sum(1 for _ in reader) > 500
    header = (log / "signals.csv").read_text().splitlines()[0].split(",")
    assert header[:3] == ["time_s", "valve_current_mA", "load_resistance_Nsm5"]


def test_quick_start_defaults_close_the_loop_at_50_rad_s(capsys: pytest.CaptureFixture[str]) -> None:
    # `hil-plant run` with no arguments: hst, virtual bus, in-process controller, 5 s. Simulated
    # time here so that the test never sleeps.
    assert main(["run", "--json", "--channel", channel(), "--simulated-time"]) == 0
    summary = last_json(capsys.readouterr().out)
    assert summary["plant"] == "hst"
    assert summary["plant_time_s"] == pytest.approx(5.0)
    final = summary["final"]
    assert isinstance(final, dict)
    assert final["readings"]["speed_rad_s"] == pytest.approx(50.0, abs=0.2)
    peers = summary["peers"]
    assert isinstance(peers, list) and peers[0]["setpoint"] == 50.0


def test_run_cylinder_with_setpoint(capsys: pytest.CaptureFixture[str]) -> None:
    args = [
        "run",
        "cylinder",
        "--json",
        "--channel",
        channel(),
        "--simulated-time",
        "--duration",
        "1.5",
        "--setpoint",
        "80",
    ]
    assert main(args) == 0
    summary = last_json(capsys.readouterr().out)
    final = summary["final"]
    assert isinstance(final, dict)
    assert final["readings"]["position_mm"] == pytest.approx(80.0, abs=0.5)


def test_run_without_controller_ends_safe(capsys: pytest.CaptureFixture[str]) -> None:
    args = [
        "run",
        "--json",
        "--channel",
        channel(),
        "--simulated-time",
        "--duration",
        "0.1",
        "--no-controller",
    ]
    assert main(args) == 0
    summary = last_json(capsys.readouterr().out)
    assert summary["state"] == "Safe"
    assert "peers" not in summary


def write_config(tmp_path: Path, bus_yaml: str) -> Path:
    source = Path(__file__).resolve().parent.parent / "configs" / "hst_dasgupta2006.yaml"
    text = source.read_text()
    text = text[: text.index("\nbus:")] + "\n" + bus_yaml
    path = tmp_path / "hst_custom.yaml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["run", "--duration", "abc"], "invalid float value"),
        (["run", "--duration", "-1"], "--duration"),
        (["run", "no/such/config.yaml"], "no/such/config.yaml: file not found"),
        (["run", "--interface", "nosuch"], "--interface"),
        (["run", "--rx-timeout-cycles", "0"], "--rx-timeout-cycles"),
        (["run", "--bitrate", "-5"], "--bitrate"),
        (["run", "--rate-hz", "5"], "--rate-hz"),
        (["run", "--on-bus-loss", "retry"], "invalid choice"),
        (["run", "--interface", "socketcan", "--simulated-time"], "--simulated-time"),
        (["run", "--simulated-time", "--duration", "0"], "--simulated-time"),
        (["run", "--no-controller", "--setpoint", "3"], "--setpoint"),
        (["run", "--with-controller", "--no-controller"], "not allowed with"),
        (["bench", "loop", "--duration", "0"], "--duration"),
        (["bench", "loop", "--rates", "fast"], "--rates"),
        (["bench", "nosuch"], "invalid choice"),
    ],
)
def test_bad_arguments_exit_2_with_error(
    args: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    try:
        status = main(args)
    except SystemExit as exit_:  # argparse's own refusals
        status = int(exit_.code or 0)
    err = capsys.readouterr().err
    assert status == 2
    assert err.startswith("error:")
    assert message in err
    assert "Traceback" not in err


def test_faults_option_without_a_loader_says_what_it_needs(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import hil_plant.faults as faults

    monkeypatch.delattr(faults, "load_fault_script", raising=False)
    assert main(["run", "--faults", "faults.yaml", "--simulated-time", "--channel", channel()]) == 2
    assert "fault scripts need hil_plant.faults" in capsys.readouterr().err


def test_fault_script_reaches_the_loop_hooks(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import hil_plant.faults as faults

    if not hasattr(faults, "load_fault_script"):
        pytest.skip("hil_plant.faults has no load_fault_script in this build")
    missing = tmp_path / "missing.yaml"
    assert main(["run", "--faults", str(missing), "--simulated-time", "--channel", channel()]) == 2
    assert str(missing) in capsys.readouterr().err
    script = tmp_path / "silent.yaml"
    script.write_text(
        "faults:\n  - {id: cut, kind: silent, target: HstValveCmd, at_s: 0.5, duration_s: 0.2}\n"
    )
    args = ["run", "--json", "--faults", str(script), "--simulated-time", "--duration", "1.5"]
    args += ["--channel", channel()]
    assert main(args) == 0
    summary = last_json(capsys.readouterr().out)
    supervision = summary["supervision"]
    assert isinstance(supervision, dict)
    assert supervision["rx_timeouts"] == 1 and supervision["recoveries"] == 1
    events = summary["fault_events"]
    assert isinstance(events, list) and [event["event"] for event in events] == ["start", "end"]


def test_bench_kind_not_in_this_build_says_so(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from hil_plant.subcommands.bench import BENCHMARKS, Benchmark

    monkeypatch.setitem(BENCHMARKS, "later", Benchmark("hil_plant.bench.later", "run_later_bench", "not yet"))
    assert main(["bench", "later"]) == 2
    assert "needs hil_plant.bench.later, which this build does not have yet" in capsys.readouterr().err


def test_bad_bus_section_names_the_file_and_key_path(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = write_config(tmp_path, "bus:\n  rx_timeout_cycles: 0\n")
    assert main(["run", str(path), "--simulated-time", "--duration", "0.1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {path}: bus.rx_timeout_cycles:")


def test_unknown_bus_key_and_bad_signal_map(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write_config(tmp_path, "bus:\n  interfce: virtual\n")
    assert main(["run", str(path), "--simulated-time", "--duration", "0.1"]) == 2
    assert "bus.interfce: unknown key" in capsys.readouterr().err
    path = write_config(
        tmp_path, "bus:\n  signals:\n    commands: {valve_current_mA: HstValveCmd.NoSuchSignal}\n"
    )
    assert main(["run", str(path), "--simulated-time", "--duration", "0.1"]) == 2
    assert "NoSuchSignal" in capsys.readouterr().err


def test_bus_that_cannot_be_opened_exits_3(capsys: pytest.CaptureFixture[str]) -> None:
    # No such SocketCAN interface here (no AF_CAN at all on the build machines).
    status = main(["run", "--interface", "socketcan", "--channel", "nosuchcan9", "--duration", "0.1"])
    assert status == 3
    assert capsys.readouterr().err.startswith("error: bus:")


def test_sigint_stops_a_wall_clock_run_cleanly_with_logs_flushed(tmp_path: Path) -> None:
    """A real process on the wall clock: SIGINT ends it with status 0, the summary printed last and
    every log complete (polls for readiness and exit; never waits a fixed time)."""
    import signal
    import subprocess
    import sys
    import time

    log = tmp_path / "run"
    process = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "hil_plant.cli",
            "run",
            "--json",
            "--duration",
            "0",
            "--channel",
            channel(),
            "--log",
            str(log),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 120.0
        csv_path = log / "signals.csv"
        while not (csv_path.exists() and csv_path.read_text().count("\n") > 100):
            assert process.poll() is None, process.stderr.read() if process.stderr else ""
            assert time.monotonic() < deadline, "the run did not start logging"
            time.sleep(0.05)  # polling interval
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=60.0)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    assert process.returncode == 0, err
    summary = last_json(out)
    run = summary["run"]
    assert isinstance(run, dict) and run["stopped_early"] is True
    rows = (log / "signals.csv").read_text().splitlines()
    assert len(rows) - 1 == summary["frames"]
    assert json.loads((log / "summary.json").read_text())["frames"] == summary["frames"]
    with can.LogReader(log / "frames.log") as reader:
        frames = sum(1 for _ in reader)
    bus = summary["bus"]
    assert isinstance(bus, dict)
    assert frames == bus["rx_frames"] + bus["tx_frames"]


@pytest.mark.parametrize(
    ("on_loss", "status", "said"), [("stop", 3, "error: bus: lost"), ("continue", 0, "warning: bus: lost")]
)
def test_lost_bus_at_the_cli(
    on_loss: str, status: int, said: str, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import importlib

    from can.interfaces.virtual import VirtualBus

    # The package exports a function of the module's name: reach the module itself.
    open_bus_module = importlib.import_module("hil_plant.bus.open_bus")

    class FailingAfter(VirtualBus):
        """Works for 300 sends, then every call fails as after ``ip link del``."""

        sends = 0

        def send(self, msg: can.Message, timeout: float | None = None) -> None:
            self.sends += 1
            if self.sends > 300:
                raise can.CanOperationError("Failed to transmit: No such device [Error Code 19]")
            super().send(msg, timeout)

        def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
            if self.sends > 300:
                raise can.CanOperationError("Error receiving: No such device [Error Code 19]")
            result: tuple[can.Message | None, bool] = super()._recv_internal(timeout)
            return result

    monkeypatch.setattr(open_bus_module, "open_bus", lambda config: FailingAfter(channel=config.channel))
    args = ["run", "--json", "--simulated-time", "--duration", "3", "--no-controller", "--channel", channel()]
    assert main([*args, "--on-bus-loss", on_loss]) == status
    captured = capsys.readouterr()
    assert said in captured.err
    summary = last_json(captured.out)
    bus = summary["bus"]
    assert isinstance(bus, dict) and bus["lost"] is True
    expected_s = pytest.approx(1.3, abs=0.05) if on_loss == "stop" else pytest.approx(3.0)
    assert summary["plant_time_s"] == expected_s
