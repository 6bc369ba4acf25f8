"""The plant loop's bus link: receiving and sending, the receive filter, bus loss and reconnection.

Receive: every frame the bus is drained without blocking (``recv(timeout=0)`` until None). With
``bus.rx_filter: plant_ids`` (the default) the bus passes only the IDs the plant receives (set
before the first drain of each bus: the kernel filters on SocketCAN, hil_plant's virtual bus in
Python and counts; a bus that could only filter by python-can's generic software filter gets none),
so other traffic never costs a frame its time; the summary's ``bus.rx_filter`` says what was kept
away and ``bus.rx_rate`` each command's accepted rate against its DBC cycle (``over_rate``: a
flood). Send: each frame as encoded, send errors counted.

Bus lost: every bus call has failed for ``bus.loss_timeout_s`` (1 s; ``ip link del``, a USB adapter
pulled). From then until the bus is back the supervised commands take their safe values and the
state is Safe (reason "bus lost"; the DBC's State has no value of its own for it, and nothing
reaches the bus anyway), each loss and each return is an event (plant time, reason) in the
summary's ``bus.events`` and ``state_changes``, and ``notify`` gets one line. Then, by
``bus.on_loss``:

    stop         the loop stops (``hil-plant run`` exits 3)
    continue     (the default) the same bus is called every frame as before, failures counted; the
                 first call that works again ends the loss ("bus back")
    reconnect    the lost bus is shut down and no longer called (nothing is received; what is due is
                 encoded and counted in ``tx_unsent``); after ``reconnect.initial_backoff_s`` the
                 bus is opened anew, after each failed open (counted) the wait grows by ``factor``
                 up to ``max_backoff_s``; ``max_attempts`` failed opens of one loss (0: no limit)
                 stop the loop. Attempts are due by the loop's clock and checked once a frame after
                 its deadline; on the wall clock the open runs in a thread of its own
                 (``hil_plant.runtime.reconnect``), so a slow or hanging open never holds the loop up;
                 in simulated time it runs in the frame. A bus that opens replaces the lost one
                 ("bus reconnected"), and the loop goes on as usual: the RX supervision recovers on
                 the first valid command.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import can

from hil_plant.bus.codec import PlantCodec
from hil_plant.bus.open_bus import shutdown_quietly
from hil_plant.bus.rx_filter import filter_place, receive_filters
from hil_plant.bus.sysfs import interface_counters
from hil_plant.runtime.clock import Clock, WallClock
from hil_plant.runtime.plant_state import MAX_STATE_CHANGES, PlantStateMachine
from hil_plant.runtime.problems import LoopProblems
from hil_plant.runtime.reconnect import BusFactory, BusOpening
from hil_plant.runtime.settings import LoopSettings, describe_bus

__all__ = ["BusLink"]

_BUS_ERRORS = (can.CanError, OSError, ValueError, TypeError)
#: A received message accepted at more than this times its DBC cycle rate is reported over rate.
_OVER_RATE_FACTOR = 1.5


class _DetachedBus(can.BusABC):
    """Stands in for a lost bus while ``on_loss: reconnect`` waits: receives nothing (the link
    sends nothing to it, see ``BusLink.bus_offline``)."""

    def __init__(self) -> None:
        super().__init__(channel="detached")

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        raise can.CanOperationError("the bus is lost; reconnecting")

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        return None, False


class BusLink:
    """The plant loop's CAN bus as the loop sees it (module docstring).

    Parameters
    ----------
    settings : LoopSettings
        The ``bus`` section of the plant config: the bus config, ``rx_filter``, ``on_loss``,
        ``loss_timeout_s`` and ``reconnect``.
    bus : can.BusABC
        The bus the loop starts on; after a reconnection, the bus that replaced it.
    clock : Clock
        The loop's clock: a loss is declared, and a reconnection attempt is due, by it.
    codec : PlantCodec
        The plant's codec: the IDs the receive filter passes and the messages whose accepted
        rate is reported.
    states : PlantStateMachine
        Told when the bus is lost and back (the plant is Safe meanwhile); the loss events go
        among its state changes.
    problems : LoopProblems
        Where the last bus error is kept and a failing ``notify`` is counted.
    on_lost : callable ``() -> None``
        Called at a loss, after the state: the frame pipeline puts the commands to their safe
        values at once (a stop runs no further frame).
    request_stop : callable ``() -> None``
        Stops the loop (``on_loss: stop``, or reconnection given up).
    bus_factory : callable ``() -> can.BusABC``, optional
        Opens the bus again for ``on_loss: reconnect``; default: ``open_bus`` of the settings' bus.
    threaded_open : bool, optional
        Open in a thread of its own (default: on the wall clock only; in simulated time the open
        runs in the frame, reproducibly).
    notify : callable ``(line) -> None``, optional
        Gets one line per loss, return and failed first reconnection attempt.
    """

    def __init__(
        self,
        settings: LoopSettings,
        bus: can.BusABC,
        clock: Clock,
        codec: PlantCodec,
        states: PlantStateMachine,
        problems: LoopProblems,
        *,
        on_lost: Callable[[], None],
        request_stop: Callable[[], None],
        bus_factory: BusFactory | None = None,
        threaded_open: bool | None = None,
        notify: Callable[[str], object] | None = None,
    ) -> None:
        self.settings = settings
        self.bus = bus
        self.clock = clock
        self.codec = codec
        self.states = states
        self.problems = problems
        self._on_lost = on_lost
        self.request_stop = request_stop
        self.rx_frames = 0
        self.rx_errors = 0
        self.tx_frames = 0
        self.tx_errors = 0
        # Since when every bus call has failed (None: the last one worked); see check_loss.
        self._bus_failing_since_ns: int | None = None
        self._bus_loss_ns = round(self.settings.loss_timeout_s * 1e9)
        self.bus_lost_reason: str | None = None
        # Bus-loss state (module docstring, "Bus lost"): lost now, the events, the reconnection.
        self.bus_down = False
        self.bus_offline = False  # reconnect: the lost bus is detached, nothing is sent
        self.bus_losses = 0
        self.bus_recoveries = 0
        self.reconnect_attempts = 0
        self.failed_opens = 0
        self.last_open_error: str | None = None
        self.reconnect_gave_up = False
        self.tx_unsent = 0
        self.bus_events: list[dict[str, Any]] = []
        self._bus_down_since_s = 0.0
        self.bus_down_s = 0.0
        self._failed_opens_this_loss = 0
        self._reconnect_due_ns = 0
        self._opening: BusOpening | None = None
        self.open_s_max = 0.0
        self.bus_factory = bus_factory
        self._threaded_open = threaded_open if threaded_open is not None else isinstance(clock, WallClock)
        self.notify = notify

        # Receive filter (settings.rx_filter; hil_plant.bus.rx_filter): set on each bus the loop
        # reads from, before its first drain; what it keeps away is counted where the bus can.
        self._rx_filters = (
            receive_filters(frame_id for frame_id, _ in codec.rx_frame_ids().values())
            if self.settings.rx_filter == "plant_ids"
            else None
        )
        self._filtered_bus: can.BusABC | None = None
        self._filtered_before = 0
        self._rx_filter_where: str | None = None
        self.rx_filter_errors = 0
        self._interface_at_start: dict[str, int] | None = None
        # Accepted frames per received message (the frame pipeline counts them as it decodes): the
        # over-rate of a flood shows against the DBC.
        self.rx_accepted: dict[str, int] = dict.fromkeys(codec.rx_message_names, 0)
        signal_map = self.settings.signal_map
        self._rx_cycle_ms = {
            name: float(signal_map.dbc.message(name).cycle_time or 0) or None
            for name in codec.rx_message_names
        }

    @property
    def opening(self) -> BusOpening | None:
        """The attempt at opening the bus again in progress, if any."""
        return self._opening

    def start(self) -> None:
        """At the run's start: the interface's own counters, to report the run's share of them."""
        if self.settings.bus.interface == "socketcan":
            self._interface_at_start = interface_counters(self.settings.bus.channel)

    def close(self) -> None:
        """At the run's end: a bus still being opened is shut down once its open returns."""
        if self._opening is not None:
            self._opening.abandon()  # a bus it opens after the run is shut down at once
            self._opening = None

    # ------------------------------------------------------------------------------ each frame

    def receive(self) -> list[can.Message]:
        """Everything waiting on the bus, never blocking (the filters set first on a new bus)."""
        bus = self.bus
        if bus is not self._filtered_bus:
            self._filter_bus(bus)
        received: list[can.Message] = []
        while True:
            try:
                message = bus.recv(timeout=0.0)
            except _BUS_ERRORS as err:
                self.rx_errors += 1
                self._bus_failed(f"bus recv: {type(err).__name__}: {err}")
                break
            if message is None:
                break
            received.append(message)
        if received:
            self._bus_failing_since_ns = None
            self.rx_frames += len(received)
        return received

    def send(self, to_send: list[can.Message]) -> list[can.Message]:
        """Send each frame; the frames sent (none while the lost bus is detached: counted unsent)."""
        if self.bus_offline:
            self.tx_unsent += len(to_send)
            return []
        bus = self.bus
        sent: list[can.Message] = []
        for message in to_send:
            try:
                bus.send(message, timeout=0.0)
            except _BUS_ERRORS as err:
                self.tx_errors += 1
                self._bus_failed(f"bus send: {type(err).__name__}: {err}")
                continue
            sent.append(message)
        if sent:
            self._bus_failing_since_ns = None
        self.tx_frames += len(sent)
        return sent

    def _filter_bus(self, bus: can.BusABC) -> None:
        """Set the receive filters on ``bus`` (a bus the loop reads from for the first time)."""
        previous = self._filtered_bus
        if previous is not None:
            self._filtered_before += _filtered_count(previous) or 0
        self._filtered_bus = bus
        self._rx_filter_where = None
        if self._rx_filters is None:
            return
        where = filter_place(bus)
        if where is None:
            # python-can's own recv(timeout=0) ends at the first frame its software filter rejects
            # (frames behind it wait a frame, then pile up): such a bus gets no filter.
            return
        try:
            bus.set_filters(self._rx_filters)
            if where == "kernel" and not getattr(bus, "_is_filtered", False):
                bus.set_filters(None)  # the kernel refused them: python-can filters in software
                where = None
        except Exception as err:  # a backend that refuses filters still delivers every frame
            self.rx_filter_errors += 1
            self.problems.last_error = f"bus set_filters: {type(err).__name__}: {err}"
            where = None
        self._rx_filter_where = where

    def _rx_filter_summary(self) -> dict[str, Any]:
        """What the receive filter kept away, where the bus or the interface counts it."""
        filtered = _filtered_count(self._filtered_bus) if self._filtered_bus is not None else None
        interface: dict[str, int] | None = None
        if self._interface_at_start is not None:
            now = interface_counters(self.settings.bus.channel) or {}
            interface = {k: now[k] - v for k, v in self._interface_at_start.items() if k in now}
        return {
            "mode": self.settings.rx_filter,
            "ids": [f"0x{f['can_id']:X}" for f in self._rx_filters or ()],
            # Where the filter runs on the current bus: "virtual" (hil_plant's virtual bus, in
            # Python, counted), "kernel" (SocketCAN), or None (no filter: every frame is decoded).
            "applied_in": self._rx_filter_where,
            # Frames the filter rejected, counted by the bus (the virtual bus); None where the
            # kernel or the adapter drops them unseen (SocketCAN): see "interface".
            "filtered_frames": (
                None
                if filtered is None and not self._filtered_before
                else (filtered or 0) + self._filtered_before
            ),
            # The interface's own counters over the run (SocketCAN, Linux): every frame it received,
            # for any socket, against bus.rx_frames that reached the plant.
            "interface": interface,
            "errors": self.rx_filter_errors,
        }

    def _rx_rate_summary(self, plant_s: float, frames: int) -> dict[str, Any]:
        """Accepted frames per second of each received message against its DBC cycle rate, over
        ``plant_s`` of plant time in ``frames`` loop frames."""
        messages: dict[str, Any] = {}
        over_rate: list[str] = []
        for name, count in self.rx_accepted.items():
            cycle_ms = self._rx_cycle_ms.get(name)
            per_s = count / plant_s if plant_s > 0 else 0.0
            entry: dict[str, Any] = {"accepted": count, "per_s": round(per_s, 3)}
            if cycle_ms:
                entry["cycle_per_s"] = round(1000.0 / cycle_ms, 3)
                entry["x_cycle"] = round(per_s * cycle_ms / 1000.0, 3)
                if per_s * cycle_ms / 1000.0 > _OVER_RATE_FACTOR:
                    over_rate.append(name)
            messages[name] = entry
        return {
            "rx_frames_per_frame": round(self.rx_frames / frames, 3) if frames else 0.0,
            "messages": messages,
            # Messages accepted at more than 1.5x their cycle rate: a flood (the newest wins).
            "over_rate": over_rate,
        }

    # ------------------------------------------------------------------------------ loss

    def _bus_failed(self, what: str) -> None:
        self.problems.last_error = what
        if self._bus_failing_since_ns is None:
            self._bus_failing_since_ns = self.clock.now_ns()

    def check_loss(self, t_s: float, stopping: bool) -> None:
        """After each frame: is the bus lost, back, or due for a reconnection attempt? No new
        attempt starts once the loop is ``stopping``."""
        if self.bus_down:
            self._while_bus_down(t_s, stopping)
            return
        since = self._bus_failing_since_ns
        if since is None or self.clock.now_ns() - since < self._bus_loss_ns:
            return
        # Lost: every bus call has failed for loss_timeout_s (the interface went away).
        last_error = self.problems.last_error
        reason = f"every bus call failed for {self.settings.loss_timeout_s:g} s (last: {last_error})"
        self.bus_lost_reason = f"t = {t_s:.3f} s: {reason}"
        self.bus_down = True
        self.bus_losses += 1
        self._bus_down_since_s = t_s
        self._failed_opens_this_loss = 0
        self.states.bus_changed(True, t_s)
        self._on_lost()
        on_loss = self.settings.on_loss
        self._bus_event(t_s, "bus lost", reason=last_error)
        if on_loss == "stop":
            then = "stopping"
            self.request_stop()
        elif on_loss == "reconnect":
            lost_bus, self.bus = self.bus, _DetachedBus()
            self.bus_offline = True
            shutdown_quietly(lost_bus)
            wait_s = self.settings.reconnect.backoff_s(0)
            self._reconnect_due_ns = self.clock.now_ns() + round(wait_s * 1e9)
            then = f"reconnecting, first attempt in {wait_s:g} s"
        else:
            then = "continuing on the same bus"
        self._say(
            f"bus {self._bus_name()} lost at t = {t_s:.3f} s: {reason}; plant in its safe state; {then}"
        )

    def _while_bus_down(self, t_s: float, stopping: bool) -> None:
        if not self.bus_offline:
            # continue: the same bus; a call that worked (send or receive) ends the loss.
            if self._bus_failing_since_ns is None and self.settings.on_loss == "continue":
                self._bus_back(t_s, "bus back", "a bus call works again")
            return
        opening = self._opening
        if opening is None:
            if stopping or self.clock.now_ns() < self._reconnect_due_ns:
                return
            self.reconnect_attempts += 1
            factory = self.bus_factory if self.bus_factory is not None else self._open_configured_bus
            self._opening = opening = BusOpening(factory, threaded=self._threaded_open)
        if not opening.done:
            return  # an open in its thread: checked again next frame
        self._opening = None
        self.open_s_max = max(self.open_s_max, opening.open_s)
        bus = opening.bus
        if bus is None:
            self.failed_opens += 1
            self._failed_opens_this_loss += 1
            self.last_open_error = opening.error
            self.problems.last_error = f"bus open: {opening.error}"
            limit = self.settings.reconnect.max_attempts
            if limit and self._failed_opens_this_loss >= limit:
                self.reconnect_gave_up = True
                self._bus_event(t_s, "bus reconnect gave up", attempts=self._failed_opens_this_loss)
                self._say(
                    f"bus {self._bus_name()}: gave up at t = {t_s:.3f} s after {limit} failed "
                    f"attempts to open it (last: {opening.error}); stopping"
                )
                self.request_stop()
                return
            wait_s = self.settings.reconnect.backoff_s(self._failed_opens_this_loss)
            self._reconnect_due_ns = self.clock.now_ns() + round(wait_s * 1e9)
            if self._failed_opens_this_loss == 1:  # the first only: the others are counted
                self._say(
                    f"bus {self._bus_name()}: reconnect attempt 1 failed at t = {t_s:.3f} s: "
                    f"{opening.error}; retrying with backoff up to "
                    f"{self.settings.reconnect.max_backoff_s:g} s"
                )
            return
        shutdown_quietly(self.bus)  # the stand-in
        self.bus = bus
        self.bus_offline = False
        self._bus_back(t_s, "bus reconnected", f"attempt {self._failed_opens_this_loss + 1} opened it")

    def _bus_back(self, t_s: float, event: str, how: str) -> None:
        down_s = t_s - self._bus_down_since_s
        self.bus_down_s += down_s
        self.bus_down = False
        self.bus_recoveries += 1
        self._bus_failing_since_ns = None
        self.states.bus_changed(False, t_s)
        details: dict[str, Any] = {"down_s": round(down_s, 6)}
        if event == "bus reconnected":
            details["attempt"] = self._failed_opens_this_loss + 1
        self._bus_event(t_s, event, **details)
        self._say(
            f"bus {self._bus_name()} {event.removeprefix('bus ')} at t = {t_s:.3f} s, "
            f"{down_s:.3f} s after the loss: {how}"
        )

    def _open_configured_bus(self) -> can.BusABC:
        from hil_plant.bus.open_bus import open_bus

        return open_bus(self.settings.bus)

    def _bus_event(self, t_s: float, event: str, **details: Any) -> None:
        entry: dict[str, Any] = {"t_s": round(t_s, 9), "event": event, **details}
        self.states.record(entry)
        if len(self.bus_events) < MAX_STATE_CHANGES:
            self.bus_events.append(entry)

    def _bus_name(self) -> str:
        return f"{self.settings.bus.interface} {self.settings.bus.channel}"

    def _say(self, line: str) -> None:
        if self.notify is None:
            return
        try:
            self.notify(line)
        except Exception as err:  # a broken stream must not stop the plant
            self.problems.internal_errors += 1
            self.problems.last_error = f"notify: {type(err).__name__}: {err}"

    # ------------------------------------------------------------------------------ reporting

    def summary(self, time_s: float, plant_s: float, frames: int) -> dict[str, Any]:
        """The summary's ``bus``, at plant time ``time_s`` (the last frame's), after ``plant_s``
        of plant time integrated in ``frames`` loop frames."""
        return {
            **describe_bus(self.settings),
            "rx_frames": self.rx_frames,
            "rx_errors": self.rx_errors,
            "tx_frames": self.tx_frames,
            "tx_errors": self.tx_errors,
            "lost": self.bus_lost_reason is not None,
            "lost_reason": self.bus_lost_reason,
            "on_loss": self.settings.on_loss,
            "bus_lost": self.bus_down,
            "losses": self.bus_losses,
            "recoveries": self.bus_recoveries,
            "down_s": round(self.bus_down_s + (time_s - self._bus_down_since_s if self.bus_down else 0.0), 6),
            "reconnect_attempts": self.reconnect_attempts,
            "failed_opens": self.failed_opens,
            "last_open_error": self.last_open_error,
            "open_s_max": round(self.open_s_max, 6),
            "reconnect_gave_up": self.reconnect_gave_up,
            "tx_unsent": self.tx_unsent,
            "events": list(self.bus_events),
            "codec": self.codec.counters.as_dict(),
            "rx_filter": self._rx_filter_summary(),
            "rx_rate": self._rx_rate_summary(plant_s, frames),
        }


def _filtered_count(bus: can.BusABC) -> int | None:
    """Frames a receive filter rejected, where the bus counts them (hil_plant's VirtualBus)."""
    count = getattr(bus, "filtered_frames", None)
    return count if isinstance(count, int) else None
