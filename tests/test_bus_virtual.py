"""hil_plant.bus.virtual.VirtualBus: python-can's virtual bus with a faster send and drain, frame
for frame the same as python-can's, on python-can's channels; the drain reads past filtered frames."""

from __future__ import annotations

import itertools

import can
import pytest
from can.interfaces.virtual import VirtualBus as CanVirtualBus

from hil_plant.bus.open_bus import BusConfig, open_bus
from hil_plant.bus.virtual import VirtualBus

_channels = itertools.count()

FIELDS = (
    "timestamp",
    "arbitration_id",
    "is_extended_id",
    "is_remote_frame",
    "is_error_frame",
    "channel",
    "dlc",
    "data",
    "is_fd",
    "is_rx",
    "bitrate_switch",
    "error_state_indicator",
)

FRAMES = [
    can.Message(arbitration_id=0x123, is_extended_id=False, data=bytearray(b"\x01\x02\x03")),
    can.Message(arbitration_id=0x1ABCDEF, is_extended_id=True, data=b"\xff" * 8, timestamp=12.5),
    can.Message(arbitration_id=0x7FF, is_extended_id=False, is_remote_frame=True, dlc=4),
    can.Message(is_error_frame=True, arbitration_id=0, data=b""),
    can.Message(
        arbitration_id=0x10,
        is_extended_id=False,
        is_fd=True,
        bitrate_switch=True,
        error_state_indicator=True,
        data=bytes(range(64)),
    ),
    can.Message(arbitration_id=0x11, is_extended_id=False, data=[1, 2, 3]),
    can.Message(arbitration_id=0x12, is_extended_id=False, dlc=8, data=None),
]


def _channel() -> str:
    return f"hil_plant_test_virtual_{next(_channels)}"


def _fields(message: can.Message) -> tuple[object, ...]:
    return tuple(getattr(message, name) for name in FIELDS)


@pytest.mark.parametrize("preserve_timestamps", [True, False])
def test_frames_arrive_as_python_can_delivers_them(preserve_timestamps: bool) -> None:
    """The same frame sent by python-can's bus and by ours arrives with the same fields."""
    channel = _channel()
    ours = VirtualBus(channel=channel, preserve_timestamps=preserve_timestamps)
    theirs = CanVirtualBus(channel=channel, preserve_timestamps=preserve_timestamps)
    listener = CanVirtualBus(channel=channel)
    try:
        for frame in FRAMES:
            theirs.send(frame)
            ours.send(frame)
            by_theirs = listener.recv(timeout=0.0)
            by_ours = listener.recv(timeout=0.0)
            assert by_theirs is not None and by_ours is not None
            if not preserve_timestamps:
                by_ours.timestamp = by_theirs.timestamp  # time.time() at each send
            assert _fields(by_ours) == _fields(by_theirs)
            assert by_ours.data is not frame.data  # a copy: the sender may reuse its buffer
            # What python-can's bus sent to ours arrives through our drain unchanged.
            at_ours = ours.recv(timeout=0.0)
            assert at_ours is not None
            if not preserve_timestamps:
                at_ours.timestamp = by_theirs.timestamp
            assert _fields(at_ours) == _fields(by_theirs)
            assert ours.recv(timeout=0.0) is None
    finally:
        for bus in (ours, theirs, listener):
            bus.shutdown()


def test_own_messages_and_order() -> None:
    channel = _channel()
    echo = VirtualBus(channel=channel, receive_own_messages=True)
    other = VirtualBus(channel=channel)
    try:
        for k in range(5):
            echo.send(can.Message(arbitration_id=k, is_extended_id=False, data=[k]))
        own = [echo.recv(timeout=0.0) for _ in range(5)]
        seen = [other.recv(timeout=0.0) for _ in range(5)]
        assert [m.arbitration_id for m in own if m is not None] == list(range(5))
        assert all(m is not None and not m.is_rx for m in own)
        assert [m.arbitration_id for m in seen if m is not None] == list(range(5))
        assert all(m is not None and m.is_rx for m in seen)
        assert echo.recv(timeout=0.0) is None and other.recv(timeout=0.0) is None
        # A blocking receive goes through python-can unchanged.
        echo.send(can.Message(arbitration_id=9, is_extended_id=False))
        message = other.recv(timeout=0.5)
        assert message is not None and message.arbitration_id == 9
    finally:
        echo.shutdown()
        other.shutdown()


def test_drain_reads_past_filtered_frames_and_counts_them() -> None:
    """python-can's recv(timeout=0) stops at the first frame a filter rejects; ours keeps reading."""
    channel = _channel()
    filters = [{"can_id": 0x100, "can_mask": 0x7FF, "extended": False}]
    plant = VirtualBus(channel=channel, can_filters=filters)
    stock = CanVirtualBus(channel=channel, can_filters=filters)
    node = VirtualBus(channel=channel)
    try:
        for frame_id in (0x600, 0x601, 0x100, 0x602, 0x100):
            node.send(can.Message(arbitration_id=frame_id, is_extended_id=False, data=[1]))
        node.send(can.Message(arbitration_id=0x100, is_extended_id=True, data=[1]))  # extended: no
        drained = []
        while (message := plant.recv(timeout=0.0)) is not None:
            drained.append(message.arbitration_id)
        assert drained == [0x100, 0x100]
        assert plant.filtered_frames == 4
        assert stock.recv(timeout=0.0) is None  # python-can: the first frame fails the filter
    finally:
        for bus in (plant, stock, node):
            bus.shutdown()


def test_bounded_queue_and_closed_bus() -> None:
    channel = _channel()
    small = VirtualBus(channel=channel, rx_queue_size=2)
    node = VirtualBus(channel=channel)
    try:
        node.send(can.Message(arbitration_id=1, is_extended_id=False))
        node.send(can.Message(arbitration_id=2, is_extended_id=False))
        with pytest.raises(can.CanOperationError):
            node.send(can.Message(arbitration_id=3, is_extended_id=False), timeout=0.0)
        assert [small.recv(timeout=0.0).arbitration_id for _ in range(2)] == [1, 2]  # type: ignore[union-attr]
        assert small.recv(timeout=0.0) is None
    finally:
        small.shutdown()
        node.shutdown()
    with pytest.raises(can.CanOperationError):
        small.recv(timeout=0.0)
    with pytest.raises(can.CanOperationError):
        small.send(can.Message(arbitration_id=1))


def test_open_bus_gives_the_fast_virtual_bus() -> None:
    bus = open_bus(BusConfig(interface="virtual", channel=_channel()))
    try:
        assert isinstance(bus, VirtualBus)
    finally:
        bus.shutdown()


@pytest.mark.parametrize(
    "filters",
    [
        [{"can_id": 0x100, "can_mask": 0x1FFFFFFF}, {"can_id": 0x1ABCDEF, "can_mask": 0x1FFFFFFF}],
        [{"can_id": 0x100, "can_mask": 0x700}, {"can_id": 0x55, "can_mask": 0x1FFFFFFF, "extended": True}],
        None,
    ],
    ids=["exact_ids", "masks_and_extended", "none"],
)
def test_filters_pass_what_python_cans_filter_passes(filters: list[dict[str, int]] | None) -> None:
    import random

    rng = random.Random(3)
    channel = _channel()
    ours = VirtualBus(channel=channel, can_filters=filters)
    node = VirtualBus(channel=channel)
    try:
        frames = []
        for _ in range(400):
            extended = rng.random() < 0.5
            frame_id = rng.choice(
                [0x100, 0x1ABCDEF, 0x55, 0x155, rng.randrange(1 << (29 if extended else 11))]
            )
            if not extended:
                frame_id &= 0x7FF
            frames.append(can.Message(arbitration_id=frame_id, is_extended_id=extended, data=[1]))
        for frame in frames:
            node.send(frame)
        passed = []
        while (message := ours.recv(timeout=0.0)) is not None:
            passed.append((message.arbitration_id, message.is_extended_id))
        expected = [(f.arbitration_id, f.is_extended_id) for f in frames if ours._matches_filters(f)]
        assert passed == expected
        assert ours.filtered_frames == len(frames) - len(expected)
        assert (ours._exact_ids is not None) == (
            filters is not None
            and "extended" not in str(filters)
            and all(f["can_mask"] == 0x1FFFFFFF for f in filters)
        )
    finally:
        ours.shutdown()
        node.shutdown()
