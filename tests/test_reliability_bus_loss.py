"""A bus that disappears while the plant runs, on the host: a python-can bus whose ``send`` and
``recv`` start raising (as SocketCAN's do after ``ip link del vcan0``: ``OSError: [Errno 19] No
such device`` / ``CanOperationError``), in simulated time.

What holds today: nothing raises out of the loop, every failed call is counted, the error is
named in the summary, and with no command arriving the RX-timeout supervision puts the plant in
its safe state (valve command 0). The bus-lost state itself (a state and message of its own, then
``bus.on_loss: stop`` or ``reconnect`` with backoff) is not in ``hil_plant.runtime`` yet: those
tests are marked xfail with what the loop still needs.
"""

from __future__ import annotations

import errno
import itertools
from typing import Any

import can
import pytest

from hil_plant.config import load_config, resolve_config
from hil_plant.controllers import ReferenceController
from hil_plant.runtime.clock import SimulatedClock
from hil_plant.runtime.loop import PlantLoop

CONFIG = load_config(resolve_config("hst"))
_channels = itertools.count()
LOOP_NEEDS = (
    "hil_plant.runtime.loop/settings: no bus-lost state yet (bus send/recv errors -> bus lost -> safe "
    "state, a clear message, then bus.on_loss: stop | reconnect with backoff)"
)


class VanishingBus(can.BusABC):
    """A virtual bus that behaves like a SocketCAN bus whose interface was deleted once ``vanish()``
    is called: every send and recv raises ENODEV."""

    def __init__(self, channel: str) -> None:
        self.inner = can.Bus(interface="virtual", channel=channel)
        self.gone = False
        self.failed_calls = 0
        super().__init__(channel=channel)

    def vanish(self) -> None:
        self.gone = True

    def _fail(self) -> None:
        self.failed_calls += 1
        raise can.CanOperationError("Failed to transmit: [Errno 19] No such device", errno.ENODEV)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if self.gone:
            self._fail()
        self.inner.send(msg, timeout)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if self.gone:
            self._fail()
        return self.inner.recv(timeout=timeout), False

    def shutdown(self) -> None:
        self.inner.shutdown()
        super().shutdown()


def _run_with_loss(loss_at_s: float = 0.5, after_s: float = 0.5) -> tuple[PlantLoop, dict[str, Any], int]:
    channel = f"hil_plant_bus_loss_{next(_channels)}"
    plant_bus = VanishingBus(channel)
    controller_bus = can.Bus(interface="virtual", channel=channel)
    try:
        controller = ReferenceController("hst", controller_bus, setpoint=50.0)
        loop = PlantLoop(CONFIG, plant_bus, SimulatedClock(), peers=[controller])
        loop.run(duration_s=loss_at_s)
        assert loop.state_name == "Running"
        plant_bus.vanish()
        loop.run(duration_s=after_s)
        summary = loop.close()
    finally:
        plant_bus.shutdown()
        controller_bus.shutdown()
    return loop, summary, plant_bus.failed_calls


def test_lost_bus_is_counted_and_the_plant_goes_safe() -> None:
    loop, summary, failed_calls = _run_with_loss()
    bus = summary["bus"]
    assert bus["rx_errors"] + bus["tx_errors"] == failed_calls > 0
    assert bus["rx_errors"] > 0 and bus["tx_errors"] > 0
    assert summary["problems"]["internal_errors"] == 0
    assert "No such device" in summary["problems"]["last_error"]
    # No command arrives any more: the supervision puts the valve in its safe position.
    assert summary["state"] == "Safe"
    assert summary["supervision"]["rx_timeout_now"] is True
    assert loop.commands["valve_current_mA"] == 0.0


@pytest.mark.xfail(reason=LOOP_NEEDS, strict=True)
def test_lost_bus_has_its_own_state_and_message() -> None:
    _, summary, _ = _run_with_loss()
    assert "bus_lost" in summary["bus"] or summary["state"] == "BusLost"


@pytest.mark.xfail(reason=LOOP_NEEDS, strict=True)
def test_on_loss_stop_ends_the_run() -> None:
    loop, summary, _ = _run_with_loss(after_s=5.0)
    # bus.on_loss: stop (the default to build) ends the run soon after the loss, with the reason.
    assert loop.stop_requested
    assert summary["plant_time_s"] < 1.0
