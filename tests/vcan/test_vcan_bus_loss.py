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
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from .children import CHANNEL, EXIT_TIMEOUT_S, Child, child_env, wait_for

pytestmark = pytest.mark.vcan

READY_TIMEOUT_S = 600.0
EVENT_TIMEOUT_S = 120.0
# 50 Hz and a wide RX timeout: the emulated guest cannot keep the 1 kHz default (see test_vcan_loop).
PLANT_RATE_HZ = "50"
RX_TIMEOUT_CYCLES = "200"


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, timeout=30)


def _csv_rows(path: Path) -> int:
    try:
        return path.read_text(encoding="utf-8").count("\n")
    except FileNotFoundError:
        return 0


def _plant_command(log_dir: Path, on_loss: str, controller: str = "--with-controller") -> list[str]:
    return [
        sys.executable, "-m", "hil_plant.cli", "run", "hst", "--interface", "socketcan",
        "--channel", CHANNEL, controller, "--duration", "0", "--rate-hz", PLANT_RATE_HZ,
        "--rx-timeout-cycles", RX_TIMEOUT_CYCLES, "--log", str(log_dir), "--on-bus-loss", on_loss,
    ]  # fmt: skip


class PlantRun(Child):
    """One ``hil-plant run`` under the bus loss, its logs in ``folder/log``."""

    def __init__(self, folder: Path, on_loss: str, controller: str) -> None:
        self.log_dir = folder / "log"
        # the numba cache the VM runner warmed on the host wins: compiling in the guest takes minutes
        env = child_env(folder / "numba")
        super().__init__(_plant_command(self.log_dir, on_loss, controller), folder, "plant", env)

    def summary(self) -> dict[str, Any]:
        result: dict[str, Any] = json.loads((self.log_dir / "summary.json").read_text(encoding="utf-8"))
        return result

    def running(self) -> bool:
        return _csv_rows(self.log_dir / "signals.csv") > 60


@dataclass
class BusLoss:
    """Three plants on vcan0 when it was deleted, one per ``--on-bus-loss`` policy."""

    continuing: PlantRun
    stopping: PlantRun
    reconnecting: PlantRun
    controller_frames_accepted: int


@pytest.fixture(scope="module")
def bus_loss(tmp_path_factory: pytest.TempPathFactory) -> Iterator[BusLoss]:
    """All three plants start together (a process start costs most of a minute in the emulated
    guest, and they overlap), vcan0 is deleted under them once, and then re-created."""
    import can

    from hil_plant.bus.plant_maps import PLANT_STATE_RUNNING
    from hil_plant.controllers import ReferenceController

    if shutil.which("ip") is None or os.geteuid() != 0:
        pytest.skip("needs root and iproute2 to delete and re-create vcan0")
    folder = tmp_path_factory.mktemp("bus_loss")
    continuing = PlantRun(folder / "continue", "continue", "--with-controller")
    stopping = PlantRun(folder / "stop", "stop", "--with-controller")
    # No in-process controller: its own bus would be lost with vcan0. The controller is this test,
    # on a bus it opens on the re-created vcan0.
    reconnecting = PlantRun(folder / "reconnect", "reconnect", "--no-controller")
    plants = (continuing, stopping, reconnecting)
    controller_bus: can.BusABC | None = None
    try:
        for plant in plants:
            wait_for(f"plant {plant.log_dir.parent.name} running", plant.running, READY_TIMEOUT_S, plant)
        _ip("link", "del", "dev", CHANNEL)
        # --on-bus-loss stop: the run ends by itself, naming the lost bus.
        stopping.popen.wait(timeout=EVENT_TIMEOUT_S)
        # continue: the plant outlives the loss; it says so, and its log keeps growing.
        wait_for("bus lost said", lambda: " lost at t = " in continuing.stderr, EVENT_TIMEOUT_S, continuing)
        rows_at_message = _csv_rows(continuing.log_dir / "signals.csv")
        wait_for(
            "plant alive after the loss",
            lambda: _csv_rows(continuing.log_dir / "signals.csv") > rows_at_message + 100,
            EVENT_TIMEOUT_S,
            continuing,
        )
        assert continuing.popen.poll() is None
        # reconnect: an attempt while vcan0 is gone fails (and is counted); then vcan0 comes back.
        wait_for(
            "bus lost said", lambda: " lost at t = " in reconnecting.stderr, EVENT_TIMEOUT_S, reconnecting
        )
        wait_for(
            "a failed attempt said",
            lambda: "attempt 1 failed" in reconnecting.stderr,
            EVENT_TIMEOUT_S,
            reconnecting,
        )
        _ip("link", "add", "dev", CHANNEL, "type", "vcan")
        _ip("link", "set", "up", CHANNEL)
        wait_for(
            "reconnected said",
            lambda: "reconnected at t = " in reconnecting.stderr,
            EVENT_TIMEOUT_S,
            reconnecting,
        )
        # The loop runs again: a controller on the new vcan0 hears the plant and, commanding it,
        # brings it from its safe state back to Running (the RX time-out recovers as usual). The
        # continuing plant's socket belonged to the deleted vcan0: it stays lost and silent.
        controller_bus = can.Bus(interface="socketcan", channel=CHANNEL)
        controller = ReferenceController("hst", controller_bus, setpoint=50.0)
        began = time.monotonic()
        deadline = began + EVENT_TIMEOUT_S
        while controller.plant_state != PLANT_STATE_RUNNING:
            if time.monotonic() > deadline or reconnecting.popen.poll() is not None:
                why = reconnecting.stderr[-2000:]
                pytest.fail(f"plant back to Running: not within {EVENT_TIMEOUT_S:.0f} s: {why}")
            controller.step(time.monotonic() - began)
            time.sleep(0.002)  # the controller's polling interval, not a wait for time to pass
        for plant in (continuing, reconnecting):
            plant.popen.send_signal(signal.SIGTERM)
        for plant in (continuing, reconnecting):
            plant.popen.wait(timeout=EXIT_TIMEOUT_S)
        frames_accepted = controller.frames_accepted
    finally:
        if controller_bus is not None:
            controller_bus.shutdown()
        for plant in plants:
            plant.stop(signal.SIGKILL)
        if not Path(f"/sys/class/net/{CHANNEL}").exists():  # for the tests that follow in this guest
            _ip("link", "add", "dev", CHANNEL, "type", "vcan")
            _ip("link", "set", "up", CHANNEL)
    yield BusLoss(continuing, stopping, reconnecting, frames_accepted)


def test_vcan0_deleted_under_a_running_plant(bus_loss: BusLoss) -> None:
    plant = bus_loss.continuing
    stderr = plant.stderr
    assert plant.popen.returncode == 0, stderr[-2000:]
    assert "Traceback" not in stderr
    summary = plant.summary()
    assert summary["bus"]["tx_errors"] + summary["bus"]["rx_errors"] > 0
    assert summary["state"] == "Safe"
    assert summary["bus"]["bus_lost"] is True
    assert [event["event"] for event in summary["bus"]["events"]] == ["bus lost"]
    assert summary["problems"]["internal_errors"] == 0
    assert "warning: bus socketcan vcan0 lost at t = " in stderr and "continuing" in stderr


def test_vcan0_deleted_stops_the_plant_with_a_clear_message(bus_loss: BusLoss) -> None:
    plant = bus_loss.stopping
    stderr = plant.stderr
    assert plant.popen.returncode == 3, stderr[-2000:]
    assert "Traceback" not in stderr
    assert "error: bus: lost socketcan vcan0" in stderr and "stopping" in stderr
    summary = plant.summary()
    assert summary["state"] == "Safe" and summary["bus"]["bus_lost"] is True
    assert summary["final"]["commands"]["valve_current_mA"] == 0.0


def test_vcan0_deleted_and_recreated_the_plant_reconnects(bus_loss: BusLoss) -> None:
    plant = bus_loss.reconnecting
    stderr = plant.stderr
    assert plant.popen.returncode == 0, stderr[-2000:]
    assert "Traceback" not in stderr
    assert bus_loss.controller_frames_accepted > 0
    summary = plant.summary()
    bus = summary["bus"]
    assert [event["event"] for event in bus["events"]] == ["bus lost", "bus reconnected"]
    lost, reconnected = bus["events"]
    assert 0 < lost["t_s"] < reconnected["t_s"]
    assert bus["failed_opens"] >= 1 and bus["reconnect_attempts"] == bus["failed_opens"] + 1
    assert bus["bus_lost"] is False and bus["recoveries"] == 1
    assert summary["supervision"]["recoveries"] >= 1
    assert summary["problems"]["internal_errors"] == 0
    assert "back at the end" in stderr
