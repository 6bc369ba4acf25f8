"""The bus disappears under a running plant: ``ip link del vcan0`` while ``hil-plant run
--interface socketcan --channel vcan0`` runs (in the vcan VM, as root).

With ``--on-bus-loss continue`` the plant process keeps going without a traceback, every failed
bus call is counted and named (``No such device``), the loss is an event and a line on stderr, the
plant is in its safe state, and SIGTERM stops it cleanly with its logs and summary. With ``stop``
the run ends by itself (exit 3) with a clear message. With ``reconnect`` the plant opens vcan0
again once it is re-created (failed opens counted meanwhile), and the loop runs as before: a
controller on the new vcan0 sees the plant's frames and brings it back to Running. vcan0 is
created again afterwards for the tests that follow in the same guest. Nothing waits a fixed time:
every wait polls for a condition with a generous time-out.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

pytestmark = pytest.mark.vcan

REPO_ROOT = Path(__file__).resolve().parents[2]
CHANNEL = "vcan0"
READY_TIMEOUT_S = 600.0
EVENT_TIMEOUT_S = 120.0
EXIT_TIMEOUT_S = 120.0
POLL_S = 0.5
# 50 Hz and a wide RX timeout: the emulated guest cannot keep the 1 kHz default (see test_vcan_loop).
PLANT_RATE_HZ = "50"
RX_TIMEOUT_CYCLES = "200"


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, timeout=30)


def _wait_for(what: str, condition: Callable[[], bool], timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            pytest.fail(f"{what}: not within {timeout_s:.0f} s")
        time.sleep(POLL_S)  # a polling interval, not a wait for time to pass


@pytest.fixture
def vcan0_restored() -> Iterator[None]:
    if shutil.which("ip") is None or os.geteuid() != 0:
        pytest.skip("needs root and iproute2 to delete and re-create vcan0")
    yield
    if not Path(f"/sys/class/net/{CHANNEL}").exists():
        _ip("link", "add", "dev", CHANNEL, "type", "vcan")
        _ip("link", "set", "up", CHANNEL)


def _csv_rows(path: Path) -> int:
    try:
        return path.read_text(encoding="utf-8").count("\n")
    except FileNotFoundError:
        return 0


def _plant_env(tmp_path: Path) -> dict[str, str]:
    # a numba cache the VM runner warmed on the host wins: compiling in the guest takes minutes
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    env.setdefault("NUMBA_CACHE_DIR", str(tmp_path / "numba"))
    return env


def _plant_command(log_dir: Path, on_loss: str, controller: str = "--with-controller") -> list[str]:
    return [
        sys.executable, "-m", "hil_plant.cli", "run", "hst", "--interface", "socketcan",
        "--channel", CHANNEL, controller, "--duration", "0", "--rate-hz", PLANT_RATE_HZ,
        "--rx-timeout-cycles", RX_TIMEOUT_CYCLES, "--log", str(log_dir), "--on-bus-loss", on_loss,
    ]  # fmt: skip


def _text(path: Path) -> str:
    try:
        return path.read_text(errors="replace")
    except FileNotFoundError:
        return ""


def test_vcan0_deleted_under_a_running_plant(vcan0_restored: None, tmp_path: Path) -> None:
    log_dir = tmp_path / "log"
    env = _plant_env(tmp_path)
    command = _plant_command(log_dir, "continue")
    with open(tmp_path / "plant.out", "wb") as out, open(tmp_path / "plant.err", "wb") as err:
        plant = subprocess.Popen(command, cwd=REPO_ROOT, stdout=out, stderr=err, env=env)
        try:
            csv_path = log_dir / "signals.csv"
            _wait_for("plant running", lambda: _csv_rows(csv_path) > 60, READY_TIMEOUT_S)
            _ip("link", "del", "dev", CHANNEL)
            # The plant must outlive the loss: it says so, and its log keeps growing.
            _wait_for(
                "bus lost said", lambda: " lost at t = " in _text(tmp_path / "plant.err"), EVENT_TIMEOUT_S
            )
            rows_at_message = _csv_rows(csv_path)
            _wait_for("plant alive after the loss", lambda: _csv_rows(csv_path) > rows_at_message + 100,
                      EVENT_TIMEOUT_S)  # fmt: skip
            assert plant.poll() is None
            plant.send_signal(signal.SIGTERM)
            code = plant.wait(timeout=EXIT_TIMEOUT_S)
        finally:
            if plant.poll() is None:
                plant.kill()
                plant.wait(timeout=EXIT_TIMEOUT_S)
    stderr = (tmp_path / "plant.err").read_text(errors="replace")
    assert code == 0, stderr[-2000:]
    assert "Traceback" not in stderr
    summary = json.loads((log_dir / "summary.json").read_text(encoding="utf-8"))
    assert summary["bus"]["tx_errors"] + summary["bus"]["rx_errors"] > 0
    assert summary["state"] == "Safe"
    assert summary["bus"]["bus_lost"] is True
    assert [event["event"] for event in summary["bus"]["events"]] == ["bus lost"]
    assert summary["problems"]["internal_errors"] == 0
    assert "warning: bus socketcan vcan0 lost at t = " in stderr and "continuing" in stderr


def test_vcan0_deleted_stops_the_plant_with_a_clear_message(vcan0_restored: None, tmp_path: Path) -> None:
    log_dir = tmp_path / "log"
    env = _plant_env(tmp_path)
    command = _plant_command(log_dir, "stop")
    plant = subprocess.Popen(command, cwd=REPO_ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    try:
        _wait_for("plant running", lambda: _csv_rows(log_dir / "signals.csv") > 60, READY_TIMEOUT_S)
        _ip("link", "del", "dev", CHANNEL)
        # --on-bus-loss stop (the default is continue): the run ends by itself, naming the lost bus.
        _, stderr_bytes = plant.communicate(timeout=EVENT_TIMEOUT_S)
    finally:
        if plant.poll() is None:
            plant.kill()
            plant.communicate(timeout=EXIT_TIMEOUT_S)
    stderr = stderr_bytes.decode(errors="replace")
    assert plant.returncode == 3, stderr[-2000:]
    assert "Traceback" not in stderr
    assert "error: bus: lost socketcan vcan0" in stderr and "stopping" in stderr
    summary = json.loads((log_dir / "summary.json").read_text(encoding="utf-8"))
    assert summary["state"] == "Safe" and summary["bus"]["bus_lost"] is True
    assert summary["final"]["commands"]["valve_current_mA"] == 0.0


def test_vcan0_deleted_and_recreated_the_plant_reconnects(vcan0_restored: None, tmp_path: Path) -> None:
    import can

    from hil_plant.bus.plant_maps import PLANT_STATE_RUNNING
    from hil_plant.controllers import ReferenceController

    log_dir = tmp_path / "log"
    env = _plant_env(tmp_path)
    # No in-process controller: its own bus would be lost with vcan0. The controller is this test,
    # on a bus it opens on the re-created vcan0.
    command = _plant_command(log_dir, "reconnect", controller="--no-controller")
    err_path = tmp_path / "plant.err"
    with open(tmp_path / "plant.out", "wb") as out, open(err_path, "wb") as err:
        plant = subprocess.Popen(command, cwd=REPO_ROOT, stdout=out, stderr=err, env=env)
        controller_bus: can.BusABC | None = None
        try:
            _wait_for("plant running", lambda: _csv_rows(log_dir / "signals.csv") > 60, READY_TIMEOUT_S)
            _ip("link", "del", "dev", CHANNEL)
            _wait_for("bus lost said", lambda: " lost at t = " in _text(err_path), EVENT_TIMEOUT_S)
            # An attempt while vcan0 is gone fails (and is counted); then vcan0 comes back.
            _wait_for("a failed attempt said", lambda: "attempt 1 failed" in _text(err_path), EVENT_TIMEOUT_S)
            _ip("link", "add", "dev", CHANNEL, "type", "vcan")
            _ip("link", "set", "up", CHANNEL)
            _wait_for("reconnected said", lambda: "reconnected at t = " in _text(err_path), EVENT_TIMEOUT_S)
            # The loop runs again: a controller on the new vcan0 hears the plant and, commanding it,
            # brings it from its safe state back to Running (the RX time-out recovers as usual).
            controller_bus = can.Bus(interface="socketcan", channel=CHANNEL)
            controller = ReferenceController("hst", controller_bus, setpoint=50.0)
            began = time.monotonic()
            deadline = began + EVENT_TIMEOUT_S
            while controller.plant_state != PLANT_STATE_RUNNING:
                if time.monotonic() > deadline or plant.poll() is not None:
                    pytest.fail(
                        f"plant back to Running: not within {EVENT_TIMEOUT_S:.0f} s: "
                        f"{_text(err_path)[-2000:]}"
                    )
                controller.step(time.monotonic() - began)
                time.sleep(0.002)  # the controller's polling interval, not a wait for time to pass
            assert controller.frames_accepted > 0
            plant.send_signal(signal.SIGTERM)
            code = plant.wait(timeout=EXIT_TIMEOUT_S)
        finally:
            if controller_bus is not None:
                controller_bus.shutdown()
            if plant.poll() is None:
                plant.kill()
                plant.wait(timeout=EXIT_TIMEOUT_S)
    stderr = _text(err_path)
    assert code == 0, stderr[-2000:]
    assert "Traceback" not in stderr
    summary = json.loads((log_dir / "summary.json").read_text(encoding="utf-8"))
    bus = summary["bus"]
    assert [event["event"] for event in bus["events"]] == ["bus lost", "bus reconnected"]
    lost, reconnected = bus["events"]
    assert 0 < lost["t_s"] < reconnected["t_s"]
    assert bus["failed_opens"] >= 1 and bus["reconnect_attempts"] == bus["failed_opens"] + 1
    assert bus["bus_lost"] is False and bus["recoveries"] == 1
    assert summary["supervision"]["recoveries"] >= 1
    assert summary["problems"]["internal_errors"] == 0
    assert "back at the end" in stderr
