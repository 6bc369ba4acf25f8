"""A bus that disappears while the plant runs, on the host: a python-can bus whose ``send`` and
``recv`` start raising (as SocketCAN's do after ``ip link del vcan0``: ``OSError: [Errno 19] No
such device`` / ``CanOperationError``), in simulated time. Nothing here sleeps: the loop's clock is
a ``SimulatedClock`` and a bus "reappears" when the injected factory says so.

Every bus call failing for ``bus.loss_timeout_s`` (1 s) is a loss: the plant goes to its safe
state (valve 0, state Safe, reason "bus lost"), the loss is an event with its plant time and one
line to ``notify``; then ``bus.on_loss`` says what follows: ``stop``, ``continue`` on the same bus,
or ``reconnect`` (open it anew on a backoff schedule, never holding up the loop).
"""

from __future__ import annotations

import dataclasses
import errno
import importlib
import itertools
import json
import threading
from collections.abc import Callable
from typing import Any

import can
import pytest

from hil_plant.cli import main
from hil_plant.config import load_config, resolve_config
from hil_plant.controllers import ReferenceController
from hil_plant.runtime.clock import SimulatedClock
from hil_plant.runtime.loop import PlantLoop
from hil_plant.runtime.settings import LoopSettings, ReconnectSettings

CONFIG = load_config(resolve_config("hst"))
_channels = itertools.count()
LOSS_AT_S = 0.5
LOSS_TIMEOUT_S = 1.0  # the default bus.loss_timeout_s
DECLARED_AT_S = LOSS_AT_S + LOSS_TIMEOUT_S
FRAME_S = 0.001


class VanishingBus(can.BusABC):
    """A virtual bus that behaves like a SocketCAN bus whose interface was deleted once ``vanish()``
    is called: every send and recv raises ENODEV (until ``gone`` is cleared again)."""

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


class FlakyFactory:
    """Opens the bus again: fails ``failures`` times (as opening vcan0 does while it is gone),
    then opens a virtual bus on ``channel``; notes the loop-clock time of every call."""

    def __init__(self, channel: str, failures: int, clock: SimulatedClock) -> None:
        self.channel = channel
        self.failures = failures
        self.clock = clock
        self.calls_s: list[float] = []
        self.opened: list[can.BusABC] = []

    def __call__(self) -> can.BusABC:
        self.calls_s.append(self.clock.now_ns() / 1e9)
        if len(self.calls_s) <= self.failures:
            raise can.CanInitializationError("cannot bind to vcan0: [Errno 19] No such device")
        bus = can.Bus(interface="virtual", channel=self.channel)
        self.opened.append(bus)
        return bus


@dataclasses.dataclass
class Rig:
    loop: PlantLoop
    plant_bus: VanishingBus
    controller_bus: can.BusABC
    clock: SimulatedClock
    said: list[str]

    def shutdown(self) -> None:
        self.plant_bus.shutdown()
        self.controller_bus.shutdown()
        self.loop.bus.shutdown()


def make_rig(
    on_loss: str = "continue",
    reconnect: ReconnectSettings | None = None,
    factory: Callable[[str, SimulatedClock], Callable[[], can.BusABC]] | None = None,
    **loop_options: Any,
) -> Rig:
    channel = f"hil_plant_bus_loss_{next(_channels)}"
    settings = dataclasses.replace(
        LoopSettings.from_config(CONFIG), on_loss=on_loss, reconnect=reconnect or ReconnectSettings()
    )
    plant_bus = VanishingBus(channel)
    controller_bus = can.Bus(interface="virtual", channel=channel)
    clock = SimulatedClock()
    controller = ReferenceController("hst", controller_bus, setpoint=50.0)
    said: list[str] = []
    loop = PlantLoop(
        CONFIG,
        plant_bus,
        clock,
        settings=settings,
        peers=[controller],
        notify=said.append,
        bus_factory=factory(channel, clock) if factory is not None else None,
        **loop_options,
    )
    return Rig(loop, plant_bus, controller_bus, clock, said)


def _run_with_loss(
    on_loss: str = "continue", after_s: float = 2.0
) -> tuple[PlantLoop, dict[str, Any], int, list[str]]:
    rig = make_rig(on_loss)
    try:
        rig.loop.run(duration_s=LOSS_AT_S)
        assert rig.loop.state_name == "Running"
        rig.plant_bus.vanish()
        rig.loop.run(duration_s=after_s)
        summary = rig.loop.close()
    finally:
        rig.shutdown()
    return rig.loop, summary, rig.plant_bus.failed_calls, rig.said


def _events(summary: dict[str, Any]) -> list[tuple[str, float]]:
    return [(event["event"], event["t_s"]) for event in summary["bus"]["events"]]


def test_lost_bus_is_counted_and_the_plant_goes_safe() -> None:
    loop, summary, failed_calls, _ = _run_with_loss()
    bus = summary["bus"]
    assert bus["rx_errors"] + bus["tx_errors"] == failed_calls > 0
    assert bus["rx_errors"] > 0 and bus["tx_errors"] > 0
    assert summary["problems"]["internal_errors"] == 0
    assert "No such device" in summary["problems"]["last_error"]
    # No command arrives any more: the valve is in its safe position.
    assert summary["state"] == "Safe"
    assert summary["supervision"]["rx_timeout_now"] is True
    assert loop.commands["valve_current_mA"] == 0.0


def test_lost_bus_has_its_own_state_and_message() -> None:
    # 2 s after the loss, not 0.5 s as this test first said: a loss is declared only after
    # loss_timeout_s (1 s) of failing calls.
    _, summary, _, said = _run_with_loss(after_s=2.0)
    bus = summary["bus"]
    assert bus["bus_lost"] is True and bus["lost"] is True and bus["losses"] == 1
    assert "No such device" in bus["lost_reason"]
    assert _events(summary) == [("bus lost", pytest.approx(DECLARED_AT_S, abs=2 * FRAME_S))]
    assert bus["down_s"] == pytest.approx(LOSS_AT_S + 2.0 - DECLARED_AT_S, abs=2 * FRAME_S)
    assert summary["state"] == "Safe"
    # (Safe already by the RX time-out here: the loss is an event among the state changes.)
    assert bus["events"][0] in summary["state_changes"]
    assert len(said) == 1
    assert said[0].startswith("bus virtual hil_plant lost at t = 1.50")
    assert "No such device" in said[0] and "safe state" in said[0] and "continuing" in said[0]


def test_on_loss_stop_ends_the_run() -> None:
    # on_loss: stop, set here: the default stayed continue (see hil_plant.runtime.settings). The run
    # ends one loss time-out after the loss, at 1.5 s of plant time (this test first said < 1 s,
    # which no loss_timeout_s of 1 s can give after a loss at 0.5 s).
    loop, summary, _, said = _run_with_loss("stop", after_s=5.0)
    assert loop.stop_requested
    assert summary["plant_time_s"] == pytest.approx(DECLARED_AT_S, abs=2 * FRAME_S)
    assert summary["state"] == "Safe"
    assert loop.commands["valve_current_mA"] == 0.0
    assert summary["bus"]["bus_lost"] is True
    assert said and said[-1].endswith("stopping")


def test_continue_resumes_when_the_same_bus_works_again() -> None:
    rig = make_rig("continue")
    loop = rig.loop
    try:
        loop.run(duration_s=LOSS_AT_S)
        rig.plant_bus.vanish()
        loop.run(duration_s=2.0)
        assert loop.bus_down and loop.state_name == "Safe"
        rig.plant_bus.gone = False
        loop.run(duration_s=0.5)
        summary = loop.close()
    finally:
        rig.shutdown()
    assert [name for name, _ in _events(summary)] == ["bus lost", "bus back"]
    assert summary["bus"]["events"][1]["t_s"] == pytest.approx(LOSS_AT_S + 2.0, abs=2 * FRAME_S)
    assert summary["bus"]["bus_lost"] is False and summary["bus"]["recoveries"] == 1
    assert summary["state"] == "Running"  # the controller's commands arrive again
    assert summary["supervision"]["recoveries"] >= 1
    assert "back at t = 2.50" in rig.said[-1]


def test_reconnect_with_backoff_then_the_loop_runs_as_before() -> None:
    rig = make_rig(
        "reconnect",
        ReconnectSettings(initial_backoff_s=0.1, factor=2.0, max_backoff_s=0.5),
        factory=lambda channel, clock: FlakyFactory(channel, failures=4, clock=clock),
    )
    loop = rig.loop
    factory = loop.bus_factory
    assert isinstance(factory, FlakyFactory)
    try:
        loop.run(duration_s=LOSS_AT_S)
        rig.plant_bus.vanish()
        loop.run(duration_s=1.2)  # the loss is declared at 1.5 s
        calls_at_loss = rig.plant_bus.failed_calls
        assert loop.bus_down and loop.bus_offline and loop.state_name == "Safe"
        assert "| BUS LOST | RX TIMEOUT | Safe |" in loop.status_text()
        loop.run(duration_s=2.0)
        # The lost bus was let go of: no call on it after the loss.
        assert rig.plant_bus.failed_calls == calls_at_loss
        summary = loop.close()
    finally:
        rig.shutdown()
    # Attempts 0.1, 0.2, 0.4, 0.5 (the longest wait) and 0.5 s apart: four fail, the fifth opens.
    waits = [0.1, 0.2, 0.4, 0.5, 0.5]
    expected = list(itertools.accumulate(waits, initial=DECLARED_AT_S))[1:]
    assert factory.calls_s == pytest.approx(expected, abs=2 * FRAME_S)
    bus = summary["bus"]
    assert bus["reconnect_attempts"] == 5 and bus["failed_opens"] == 4
    assert "No such device" in bus["last_open_error"]
    assert [name for name, _ in _events(summary)] == ["bus lost", "bus reconnected"]
    reconnected = bus["events"][1]
    assert reconnected["t_s"] == pytest.approx(expected[-1], abs=2 * FRAME_S)
    assert reconnected["attempt"] == 5
    assert reconnected["down_s"] == pytest.approx(sum(waits), abs=2 * FRAME_S)
    assert bus["bus_lost"] is False and bus["recoveries"] == 1 and bus["tx_unsent"] > 0
    # After the reconnection the controller's commands arrive again: RX recovery as usual.
    assert summary["state"] == "Running"
    assert "BUS LOST" not in loop.status_text()
    assert loop.bus is factory.opened[0]
    assert summary["supervision"]["rx_timeout_now"] is False
    changes = [change.get("state") or change.get("event") for change in summary["state_changes"]]
    assert changes == ["Running", "Safe", "bus lost", "bus reconnected", "Running"]
    assert summary["problems"]["internal_errors"] == 0
    assert len(rig.said) == 3  # lost, the first failed attempt, reconnected
    assert "reconnecting, first attempt in 0.1 s" in rig.said[0]
    assert "reconnect attempt 1 failed at t = 1.60" in rig.said[1] and "No such device" in rig.said[1]
    assert "reconnected at t = 3.20" in rig.said[-1] and "attempt 5" in rig.said[-1]


def test_reconnect_gives_up_after_max_attempts() -> None:
    rig = make_rig(
        "reconnect",
        ReconnectSettings(initial_backoff_s=0.1, factor=2.0, max_backoff_s=5.0, max_attempts=3),
        factory=lambda channel, clock: FlakyFactory(channel, failures=1000, clock=clock),
    )
    loop = rig.loop
    try:
        loop.run(duration_s=LOSS_AT_S)
        rig.plant_bus.vanish()
        loop.run(duration_s=10.0)
        summary = loop.close()
    finally:
        rig.shutdown()
    assert loop.stop_requested
    gave_up_at = DECLARED_AT_S + 0.1 + 0.2 + 0.4
    assert summary["plant_time_s"] == pytest.approx(gave_up_at, abs=2 * FRAME_S)
    assert [name for name, _ in _events(summary)] == ["bus lost", "bus reconnect gave up"]
    assert summary["bus"]["reconnect_gave_up"] is True and summary["bus"]["failed_opens"] == 3
    assert summary["state"] == "Safe"
    assert "gave up" in rig.said[-1]


class HangingFactory:
    """An open that does not return until ``release`` is set (a driver probing hardware)."""

    def __init__(self, channel: str) -> None:
        self.channel = channel
        self.release = threading.Event()
        self.opened: list[can.BusABC] = []

    def __call__(self) -> can.BusABC:
        self.release.wait(timeout=60.0)
        bus = can.Bus(interface="virtual", channel=self.channel)
        self.opened.append(bus)
        return bus


def _hanging_rig() -> tuple[Rig, HangingFactory]:
    """A loop whose open runs in a thread (as on the wall clock) and hangs, its bus lost at 0.5 s."""
    rig = make_rig("reconnect", factory=lambda channel, clock: HangingFactory(channel), threaded_open=True)
    factory = rig.loop.bus_factory
    assert isinstance(factory, HangingFactory)
    rig.loop.run(duration_s=LOSS_AT_S)
    rig.plant_bus.vanish()
    return rig, factory


def test_a_hanging_open_does_not_hold_the_loop_up() -> None:
    rig, factory = _hanging_rig()
    loop = rig.loop
    try:
        frames = loop.run(duration_s=3.0)  # the attempt starts at 1.6 s and hangs
        assert frames == 3000
        assert loop.reconnect_attempts == 1 and loop.bus_down
        opening = loop.link.opening
        assert opening is not None and not opening.done
        factory.release.set()
        assert opening.wait(60.0)  # the thread's open returns (a condition, no sleep)
        loop.run(max_frames=1)
        assert not loop.bus_down and loop.bus is factory.opened[0]
        summary = loop.close()
    finally:
        factory.release.set()
        rig.shutdown()
    assert [name for name, _ in _events(summary)] == ["bus lost", "bus reconnected"]


def test_an_open_still_pending_at_the_end_is_shut_down_when_it_returns() -> None:
    rig, factory = _hanging_rig()
    loop = rig.loop
    try:
        loop.run(duration_s=2.0)
        opening = loop.link.opening
        assert opening is not None
        summary = loop.close()
        factory.release.set()
        assert opening.wait(60.0)
    finally:
        factory.release.set()
        rig.shutdown()
    assert summary["bus"]["bus_lost"] is True
    assert factory.opened and factory.opened[0]._is_shutdown
    assert opening.bus is None


def test_backoff_schedule() -> None:
    settings = ReconnectSettings(initial_backoff_s=0.1, factor=2.0, max_backoff_s=5.0)
    waits = [settings.backoff_s(n) for n in range(9)]
    assert waits == pytest.approx([0.1, 0.2, 0.4, 0.8, 1.6, 3.2, 5.0, 5.0, 5.0])
    assert ReconnectSettings(0.5, 100.0, 60.0).backoff_s(10**6) == 60.0  # no float overflow
    assert ReconnectSettings(0.5, 1.0, 60.0).backoff_s(10**6) == 0.5


def test_reconnect_settings_from_the_config() -> None:
    config = dataclasses.replace(
        CONFIG,
        bus={
            "on_loss": "reconnect",
            "reconnect": {"initial_backoff_s": 0.05, "factor": 1.5, "max_backoff_s": 2, "max_attempts": 7},
        },
    )
    settings = LoopSettings.from_config(config)
    assert settings.on_loss == "reconnect"
    assert settings.reconnect == ReconnectSettings(0.05, 1.5, 2.0, 7)
    defaults = LoopSettings.from_config(dataclasses.replace(CONFIG, bus={}))
    assert defaults.on_loss == "continue" and defaults.reconnect == ReconnectSettings()
    # A first wait longer than the default longest one raises the longest to it.
    longer = dataclasses.replace(CONFIG, bus={"reconnect": {"initial_backoff_s": 10}})
    assert LoopSettings.from_config(longer).reconnect.max_backoff_s == 10.0


def test_reconnect_at_the_cli(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    """``hil-plant run --on-bus-loss reconnect``: the bus fails after 300 sends; the loop opens it
    again through ``open_bus`` (the second open fails, the third works) and the run ends normally."""
    # The package exports a function of the module's name: reach the module itself.
    open_bus_module = importlib.import_module("hil_plant.bus.open_bus")
    opens: list[str] = []

    class FailingAfter(can.BusABC):
        def __init__(self, channel: str) -> None:
            self.inner = can.Bus(interface="virtual", channel=channel)
            self.sends = 0
            super().__init__(channel=channel)

        def send(self, msg: can.Message, timeout: float | None = None) -> None:
            self.sends += 1
            if self.sends > 300:
                raise can.CanOperationError("Failed to transmit: No such device [Error Code 19]")
            self.inner.send(msg, timeout)

        def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
            if self.sends > 300:
                raise can.CanOperationError("Error receiving: No such device [Error Code 19]")
            return self.inner.recv(timeout=timeout), False

        def shutdown(self) -> None:
            self.inner.shutdown()
            super().shutdown()

    def fake_open_bus(config: Any) -> can.BusABC:
        opens.append(str(config.channel))
        if len(opens) == 1:
            return FailingAfter(channel=config.channel)
        if len(opens) == 2:
            raise open_bus_module.BusError("cannot open virtual bus: No such device")
        return can.Bus(interface="virtual", channel=config.channel)

    monkeypatch.setattr(open_bus_module, "open_bus", fake_open_bus)
    channel = f"hil_plant_bus_loss_cli_{next(_channels)}"
    argv = ["run", "--json", "--simulated-time", "--duration", "3", "--no-controller", "--channel", channel]
    assert main([*argv, "--on-bus-loss", "reconnect"]) == 0
    captured = capsys.readouterr()
    summary = json.loads(captured.out.strip().splitlines()[-1])
    bus = summary["bus"]
    assert bus["on_loss"] == "reconnect" and bus["losses"] == 1 and bus["recoveries"] == 1
    assert bus["failed_opens"] == 1 and bus["reconnect_attempts"] == 2
    assert [event["event"] for event in bus["events"]] == ["bus lost", "bus reconnected"]
    assert summary["plant_time_s"] == pytest.approx(3.0)
    assert "warning: bus virtual " in captured.err and " lost at t = " in captured.err
    assert "reconnected at t = " in captured.err
    assert "warning: bus: lost virtual" in captured.err and "back at the end" in captured.err
    assert "Traceback" not in captured.err


@pytest.mark.parametrize("on_loss", ["stop", "continue", "reconnect"])
def test_the_plant_goes_safe_at_the_loss_even_with_a_long_rx_timeout(on_loss: str) -> None:
    """With a long RX time-out the loss is what makes the plant safe: state Safe, reason bus lost."""
    rig = make_rig(on_loss, ReconnectSettings(initial_backoff_s=60.0, max_backoff_s=60.0))
    loop = rig.loop
    loop.supervisor.limits_frames = dict.fromkeys(loop.supervisor.limits_frames, 100_000)
    try:
        loop.run(duration_s=LOSS_AT_S)
        rig.plant_bus.vanish()
        loop.run(duration_s=1.2)
        summary = loop.close()
    finally:
        rig.shutdown()
    assert summary["supervision"]["rx_timeout_now"] is False
    assert summary["state"] == "Safe" and loop.commands["valve_current_mA"] == 0.0
    assert {
        "t_s": pytest.approx(DECLARED_AT_S, abs=2 * FRAME_S),
        "state": "Safe",
        "reason": "bus lost",
    } in summary["state_changes"]
