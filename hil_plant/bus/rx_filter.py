"""Receive filters for the plant's bus.

``receive_filters(frame_ids)`` gives python-can ``can_filters`` that pass exactly the given IDs
(and each ID with the other ID length too, so the codec can still report ``id_type_mismatch``):
one filter per ID with the full 29-bit mask and no ``extended`` key. On SocketCAN python-can hands
them to the kernel (``CAN_RAW_FILTER``), which drops every other frame before it reaches the
process and counts nothing per socket; on the virtual bus python-can checks them in Python
(``hil_plant.bus.virtual.VirtualBus`` counts what they reject). Remote frames with a passed ID
still arrive (the codec counts them); error frames are not data frames: the kernel delivers them by
its own error mask, python-can's software filter drops them with the rest.
What the interface itself counts, so a run can say how much traffic the filter kept away, is read
by ``hil_plant.bus.sysfs``.
"""

from __future__ import annotations

from collections.abc import Iterable

from can.typechecking import CanFilter

from hil_plant.bus.virtual import VirtualBus

__all__ = ["filter_place", "receive_filters"]

_ID_MASK_29 = 0x1FFFFFFF


def receive_filters(frame_ids: Iterable[int]) -> list[CanFilter]:
    """``can_filters`` passing exactly ``frame_ids`` (standard or extended, either length)."""
    return [CanFilter(can_id=frame_id, can_mask=_ID_MASK_29) for frame_id in sorted(set(frame_ids))]


def filter_place(bus: object) -> str | None:
    """Where receive filters on ``bus`` would run without breaking a ``recv(timeout=0)`` drain:
    ``"virtual"`` (``hil_plant.bus.virtual.VirtualBus``: in Python, reads past rejected frames and
    counts them), ``"kernel"`` (python-can's SocketCAN bus), else ``None``: python-can's generic
    software filter returns ``None`` from ``recv(timeout=0)`` at the first rejected frame, so a
    drain would stop there and the frames behind it would pile up; such a bus gets no filter."""
    if isinstance(bus, VirtualBus):
        return "virtual"
    if type(bus).__module__.startswith("can.interfaces.socketcan"):
        return "kernel"
    return None
