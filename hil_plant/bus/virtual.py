"""python-can's ``virtual`` bus without its per-frame overhead: the same bus, a faster path.

:class:`VirtualBus` is a subclass of ``can.interfaces.virtual.VirtualBus`` on the same channel
registry, so it and plain python-can virtual buses on one channel see each other's frames (a test
may listen with ``can.Bus(interface="virtual")``). What it does differently, frame for frame the
same result:

- ``send`` copies each frame for each receiver with one ``can.Message(...)`` call and a fresh
  ``bytearray`` of the payload instead of ``copy.deepcopy`` (about 1.3 us instead of 11 us); the
  copy carries the same fields: timestamp (``time.time()`` unless ``preserve_timestamps``), the
  bus's channel, ``is_rx``.
- ``recv(timeout=0)`` (the plant loop's and the reference controller's drain) takes the next frame
  straight from the queue without python-can's timing loop and ``queue.Empty`` exception, and it
  keeps reading past frames that the receive filters (``can_filters``) reject: python-can's
  ``recv(timeout=0)`` returns ``None`` at the first rejected frame even when more are waiting, so
  a babbling node on other IDs would end every drain early. Rejected frames are counted in
  ``filtered_frames``. Filters that each pass exactly one ID of either length (full 29-bit mask, no
  ``extended`` key: ``hil_plant.bus.rx_filter``) are checked by one set lookup, with python-can's
  result. Any other timeout goes through python-can unchanged.

``hil_plant.bus.open_bus`` opens this class for ``interface: virtual``.
"""

from __future__ import annotations

import logging
import time
from typing import Any

import can
from can.interfaces import virtual as _can_virtual

__all__ = ["VirtualBus"]

_LOG = logging.getLogger("can.bus")  # python-can logs received frames there (BusABC.recv)
_Message = can.Message
_ID_MASK_29 = 0x1FFFFFFF


class VirtualBus(_can_virtual.VirtualBus):
    """python-can's virtual bus with a faster ``send`` and ``recv(timeout=0)`` (module docstring)."""

    def __init__(self, channel: Any = "channel-0", **kwargs: Any) -> None:
        super().__init__(channel=channel, **kwargs)
        #: Frames a receive filter rejected in ``recv(timeout=0)``.
        self.filtered_frames = 0
        self._pending = self.queue.queue  # the queue's deque: len() and popleft() are atomic
        # Filters that each pass one ID of either length (hil_plant.bus.rx_filter): a set lookup
        # instead of python-can's loop over the filters; None when the filters are of another kind.
        self._exact_ids: frozenset[int] | None = None
        self.set_filters(self._filters)

    def set_filters(self, filters: Any = None) -> None:
        super().set_filters(filters)
        active = self._filters
        if active and all(set(f) == {"can_id", "can_mask"} and f["can_mask"] == _ID_MASK_29 for f in active):
            self._exact_ids = frozenset(f["can_id"] & _ID_MASK_29 for f in active)
        else:
            self._exact_ids = None

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self._check_if_open()
        timestamp = msg.timestamp if self.preserve_timestamps else time.time()
        own_queue = self.queue
        channel_id = self.channel_id
        data = msg.data
        all_sent = True
        for bus_queue in self.channel:
            is_rx = bus_queue is not own_queue
            if not is_rx and not self.receive_own_messages:
                continue
            # deepcopy(msg) in python-can: a new Message with a copy of the payload; the channel it
            # copies is overwritten anyway.
            msg_copy = _Message(
                timestamp,
                msg.arbitration_id,
                msg.is_extended_id,
                msg.is_remote_frame,
                msg.is_error_frame,
                channel_id,
                msg.dlc,
                bytearray(data) if isinstance(data, bytearray) else data,
                msg.is_fd,
                is_rx,
                msg.bitrate_switch,
                msg.error_state_indicator,
            )
            try:
                bus_queue.put(msg_copy, block=True, timeout=timeout)
            except _can_virtual.queue.Full:
                all_sent = False
        if not all_sent:
            raise can.CanOperationError("Could not send message to one or more recipients")

    def recv(self, timeout: float | None = None) -> can.Message | None:
        if timeout is None or timeout > 0:
            return super().recv(timeout)
        self._check_if_open()
        pending = self._pending
        # One reader per queue (this bus), so a frame seen in the deque is still there to take. A
        # bounded queue goes through get_nowait so that a sender blocked on it is woken.
        take = pending.popleft if self.queue.maxsize <= 0 else self.queue.get_nowait
        filters = self._filters
        exact_ids = self._exact_ids
        while pending:
            msg = take()
            if filters is None or (
                (msg.arbitration_id & _ID_MASK_29) in exact_ids
                if exact_ids is not None
                else self._matches_filters(msg)
            ):
                if _LOG.isEnabledFor(self.RECV_LOGGING_LEVEL):
                    _LOG.log(self.RECV_LOGGING_LEVEL, "Received: %s", msg)
                return msg
            self.filtered_frames += 1
        return None
