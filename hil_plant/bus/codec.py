"""Canonical values <-> CAN frames, for the plant and for a controller, compiled once.

``FrameCodec`` is built from a ``SignalMap`` and the names of the messages it sends and receives.
At construction it looks every message and signal up once and keeps, per message, the raw-value
dict cantools encodes from, so the 1 kHz loop only writes numbers into prepared slots.

Sending (``encode``)
    Values come as a mapping by canonical name (a missing name keeps the value last sent) or as a
    numpy array ordered as ``tx_names``. Each value is wrapped (``wrap_period``) or clamped into
    its DBC ``[minimum, maximum]`` and every clamp is counted in ``counters.saturations[name]``;
    NaN is sent as the signal's start value and counted in ``counters.non_finite[name]``. The codec
    fills the alive counter and the CRC (``hil_plant.bus.e2e``). It never raises on values.

Receiving (``decode``)
    Every frame lands in exactly one counter of ``CodecCounters``; only an ``accepted`` frame
    changes ``received``. The checks, in order: error frame, remote frame, CAN FD frame, ID not
    received by this codec (``unknown_id``; an ID that is known with the other ID length is
    ``id_type_mismatch``), DLC or data length differing from the DBC (``wrong_length``), CRC
    (``bad_crc``), alive counter repeated (``stale_counter``) or skipping more than
    ``max_counter_jump`` (``counter_jump``), a mapped signal outside its DBC range or a
    non-finite float (``out_of_range``). It never raises on anything that arrives on the bus.

Raw values are computed here, not by cantools' scaling, so that the range check works on exact
integers: a value at the DBC limit is never rejected for a rounding error in ``raw * scale``.

``PlantCodec`` sends readings and receives commands; ``ControllerCodec`` is its counterpart for a
reference controller (sends the controller's commands, receives readings and setpoints).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar, NamedTuple, cast

import can
import numpy as np
from cantools.database.can import Message, Signal

from hil_plant.bus.e2e import e2e_crc
from hil_plant.bus.packing import Packer, compile_packer
from hil_plant.bus.signal_map import SignalMap, SignalRef

Values = Mapping[str, float] | np.ndarray
_Message = can.Message


@dataclass
class CodecCounters:
    """Frame and value counters of one codec; every received frame adds one to exactly one."""

    accepted: int = 0
    unknown_id: int = 0
    id_type_mismatch: int = 0
    wrong_length: int = 0
    bad_crc: int = 0
    stale_counter: int = 0
    counter_jump: int = 0
    out_of_range: int = 0
    undecodable: int = 0
    remote_frame: int = 0
    error_frame: int = 0
    fd_frame: int = 0
    sent: int = 0
    saturations: dict[str, int] = field(default_factory=dict)
    non_finite: dict[str, int] = field(default_factory=dict)

    RX_FIELDS: ClassVar[tuple[str, ...]] = (
        "accepted",
        "unknown_id",
        "id_type_mismatch",
        "wrong_length",
        "bad_crc",
        "stale_counter",
        "counter_jump",
        "out_of_range",
        "undecodable",
        "remote_frame",
        "error_frame",
        "fd_frame",
    )

    @property
    def received(self) -> int:
        """Frames handed to ``decode``."""
        return sum(getattr(self, name) for name in self.RX_FIELDS)

    @property
    def rejected(self) -> int:
        """Frames meant for this codec (or malformed) that it refused: not accepted, not unknown."""
        return self.received - self.accepted - self.unknown_id

    def as_dict(self) -> dict[str, Any]:
        result: dict[str, Any] = {name: getattr(self, name) for name in self.RX_FIELDS}
        result["received"] = self.received
        result["rejected"] = self.rejected
        result["sent"] = self.sent
        result["saturations"] = dict(self.saturations)
        result["non_finite"] = dict(self.non_finite)
        return result


class _Slot(NamedTuple):
    """One mapped signal of a compiled message, as plain fields for fast unpacking in the loop."""

    canonical_name: str
    value_index: int  # position in tx_names / rx_names
    position: int  # position in message.signals, the order of the packer's raw values
    minimum: float
    maximum: float
    scale: float
    offset: float
    raw_min: float  # integer signals: exact int bounds; float signals: float32-safe bounds
    raw_max: float
    is_float: bool
    wrap_period: float | None
    start_value: float


@dataclass
class _CompiledMessage:
    name: str
    message: Message
    frame_id: int
    is_extended_id: bool
    length: int
    slots: tuple[_Slot, ...]
    packer: Packer
    raw_values: list[int | float]
    crc_byte_index: int | None
    counter_position: int | None
    counter_modulo: int
    data_id: int
    cycle_time_ms: float | None
    tx_counter: int = 0
    rx_last_counter: int | None = None
    # The slots' fields that decode reads, as plain tuples (one unpacking per slot in the loop).
    rx_checks: tuple[tuple[int, bool, float, float, float, float, float, float], ...] = ()
    rx_targets: tuple[tuple[str, int], ...] = ()

    def __post_init__(self) -> None:
        self.rx_checks = tuple(
            (s.position, s.is_float, s.minimum, s.maximum, s.raw_min, s.raw_max, s.scale, s.offset)
            for s in self.slots
        )
        self.rx_targets = tuple((s.canonical_name, s.value_index) for s in self.slots)


def _float32_inside(value: float, toward: float) -> float:
    """The float32 nearest ``value`` on the side of ``toward``: float32 rounding stays inside."""
    f32 = float(np.float32(value))
    if (toward > value and f32 < value) or (toward < value and f32 > value):
        f32 = float(np.nextafter(np.float32(f32), np.float32(toward)))
    return f32


def _raw_bounds(signal: Signal, ref: SignalRef) -> tuple[float, float]:
    if ref.is_float:
        if signal.length == 32:
            return _float32_inside(ref.minimum, ref.maximum), _float32_inside(ref.maximum, ref.minimum)
        return ref.minimum, ref.maximum
    bit_min = -(2 ** (signal.length - 1)) if signal.is_signed else 0
    bit_max = 2 ** (signal.length - 1) - 1 if signal.is_signed else 2**signal.length - 1
    # A tolerance of 1e-6 LSB keeps a limit such as 6.2832 / 0.0001 from landing on 62831.99999.
    lo, hi = sorted(((ref.minimum - ref.offset) / ref.scale, (ref.maximum - ref.offset) / ref.scale))
    raw_min = max(bit_min, math.ceil(lo - 1e-6))
    raw_max = min(bit_max, math.floor(hi + 1e-6))
    return raw_min, raw_max


def _start_value(signal: Signal, ref: SignalRef) -> float:
    """The DBC start value (``GenSigStartValue``) inside the range, else 0 clamped into it."""
    initial = signal.initial
    value = float(initial) if isinstance(initial, int | float) else 0.0
    return min(max(value, ref.minimum), ref.maximum)


def _raw_of(slot: _Slot, value: float) -> int | float:
    if slot.is_float:
        return min(max(value, slot.raw_min), slot.raw_max)
    raw = round((value - slot.offset) / slot.scale)
    return int(min(max(raw, slot.raw_min), slot.raw_max))


class FrameCodec:
    """Encode the messages of ``tx_messages`` and decode those of ``rx_messages``."""

    def __init__(
        self,
        signal_map: SignalMap,
        tx_messages: Sequence[str],
        rx_messages: Sequence[str],
        *,
        max_counter_jump: int | None = None,
    ) -> None:
        self.signal_map = signal_map
        self.max_counter_jump = (
            max_counter_jump if max_counter_jump is not None else signal_map.e2e.max_counter_jump
        )
        if self.max_counter_jump < 1:
            raise ValueError("max_counter_jump must be >= 1")
        self.counters = CodecCounters()
        self._tx: dict[str, _CompiledMessage] = {}
        self._rx: dict[str, _CompiledMessage] = {}
        tx_names: list[str] = []
        rx_names: list[str] = []
        for name in tx_messages:
            self._tx[name] = self._compile(name, tx_names)
        for name in rx_messages:
            self._rx[name] = self._compile(name, rx_names)
        self.tx_names: tuple[str, ...] = tuple(tx_names)
        self.rx_names: tuple[str, ...] = tuple(rx_names)
        self.tx_message_names: tuple[str, ...] = tuple(self._tx)
        self.rx_message_names: tuple[str, ...] = tuple(self._rx)
        self._tx_index = {name: i for i, name in enumerate(self.tx_names)}
        self._rx_index = {name: i for i, name in enumerate(self.rx_names)}
        self._rx_standard = {m.frame_id: m for m in self._rx.values() if not m.is_extended_id}
        self._rx_extended = {m.frame_id: m for m in self._rx.values() if m.is_extended_id}
        for compiled in self._tx.values():
            for slot in compiled.slots:
                self.counters.saturations[slot.canonical_name] = 0
                self.counters.non_finite[slot.canonical_name] = 0
        self.received: dict[str, float] = {}
        self.received_array = np.zeros(len(self.rx_names))
        for compiled in self._rx.values():
            for slot in compiled.slots:
                self.received[slot.canonical_name] = slot.start_value
                self.received_array[slot.value_index] = slot.start_value

    def _compile(self, message_name: str, names: list[str]) -> _CompiledMessage:
        signal_map = self.signal_map
        if message_name not in signal_map.message_roles:
            raise KeyError(f"message {message_name!r} is not in the signal map")
        message = signal_map.dbc.message(message_name)
        layout = signal_map.e2e_layouts[message_name]
        positions = {signal.name: i for i, signal in enumerate(message.signals)}
        slots = []
        for ref in signal_map.signals_of_message(message_name):
            signal = message.get_signal_by_name(ref.signal_name)
            raw_min, raw_max = _raw_bounds(signal, ref)
            slots.append(
                _Slot(
                    canonical_name=ref.canonical_name,
                    value_index=len(names),
                    position=positions[ref.signal_name],
                    minimum=ref.minimum,
                    maximum=ref.maximum,
                    scale=ref.scale,
                    offset=ref.offset,
                    raw_min=raw_min,
                    raw_max=raw_max,
                    is_float=ref.is_float,
                    wrap_period=ref.wrap_period,
                    start_value=_start_value(signal, ref),
                )
            )
            names.append(ref.canonical_name)
        # Unmapped signals (reserved bits, E2E fields) are sent at their raw start value.
        raw_values: list[int | float] = [
            s.raw_initial if isinstance(s.raw_initial, int | float) else 0 for s in message.signals
        ]
        for slot in slots:
            raw_values[slot.position] = _raw_of(slot, slot.start_value)
        counter_signal = layout.counter_signal
        compiled = _CompiledMessage(
            name=message_name,
            message=message,
            frame_id=int(message.frame_id),
            is_extended_id=bool(message.is_extended_frame),
            length=int(message.length),
            slots=tuple(slots),
            packer=compile_packer(message),
            raw_values=raw_values,
            crc_byte_index=layout.crc_byte_index,
            counter_position=positions[counter_signal] if counter_signal is not None else None,
            counter_modulo=layout.counter_modulo,
            data_id=layout.data_id,
            cycle_time_ms=float(message.cycle_time) if message.cycle_time else None,
        )
        return compiled

    # ----------------------------------------------------------------------------- sending

    def tx_cycle_times_ms(self) -> dict[str, float | None]:
        """``GenMsgCycleTime`` of every sent message (``None``: on event)."""
        return {name: m.cycle_time_ms for name, m in self._tx.items()}

    def tx_index(self, canonical_name: str) -> int:
        """Position of ``canonical_name`` in an array given to ``encode``."""
        return self._tx_index[canonical_name]

    def encode(
        self,
        values: Values,
        message_names: Iterable[str] | None = None,
        timestamp: float = 0.0,
    ) -> list[can.Message]:
        """Frames for ``message_names`` (default: every sent message) from ``values``."""
        compiled = self._tx.values() if message_names is None else [self._tx[n] for n in message_names]
        return [self._encode(m, values, timestamp) for m in compiled]

    def encode_message(self, message_name: str, values: Values, timestamp: float = 0.0) -> can.Message:
        """One frame of ``message_name`` from ``values``."""
        return self._encode(self._tx[message_name], values, timestamp)

    def _encode(self, compiled: _CompiledMessage, values: Values, timestamp: float) -> can.Message:
        raw_values = compiled.raw_values
        by_name = not isinstance(values, np.ndarray)
        mapping = cast(Mapping[str, float], values)
        array = cast(np.ndarray, values)
        saturations = self.counters.saturations
        for (
            canonical_name,
            value_index,
            position,
            minimum,
            maximum,
            scale,
            offset,
            raw_min,
            raw_max,
            is_float,
            wrap_period,
            start_value,
        ) in compiled.slots:
            if by_name:
                given = mapping.get(canonical_name)
                if given is None:
                    continue  # hold the value last sent
                value = float(given)
            else:
                value = float(array[value_index])
            if value != value:  # NaN: no number to clamp; send the start value
                self.counters.non_finite[canonical_name] += 1
                value = start_value
            elif wrap_period is not None and value - value == 0.0:  # finite: wrap, don't clamp
                value = minimum + (value - minimum) % wrap_period
            if value > maximum:
                value = maximum
                saturations[canonical_name] += 1
            elif value < minimum:
                value = minimum
                saturations[canonical_name] += 1
            if is_float:
                raw_values[position] = min(max(value, raw_min), raw_max)
            else:
                raw = round((value - offset) / scale)
                # Rounding at a limit may step one LSB out of the range: pull it back.
                raw_values[position] = raw_min if raw < raw_min else raw_max if raw > raw_max else raw
        if compiled.counter_position is not None:
            raw_values[compiled.counter_position] = compiled.tx_counter
            compiled.tx_counter = (compiled.tx_counter + 1) % compiled.counter_modulo
        payload = compiled.packer.pack(raw_values)
        crc_index = compiled.crc_byte_index
        if crc_index is not None:
            payload[crc_index] = e2e_crc(payload, crc_index, compiled.data_id)
        self.counters.sent += 1
        # Positional: timestamp, arbitration_id, is_extended_id, is_remote_frame, is_error_frame,
        # channel, dlc, data, is_fd, is_rx (keywords cost a microsecond a frame more).
        return _Message(
            timestamp, compiled.frame_id, compiled.is_extended_id, False, False, None, compiled.length,
            payload, False, False,
        )  # fmt: skip

    # ----------------------------------------------------------------------------- receiving

    def rx_frame_ids(self) -> dict[str, tuple[int, bool]]:
        """(frame ID, extended) of every received message, by message name."""
        return {name: (m.frame_id, m.is_extended_id) for name, m in self._rx.items()}

    def rx_index(self, canonical_name: str) -> int:
        """Position of ``canonical_name`` in ``received_array``."""
        return self._rx_index[canonical_name]

    def decode(self, frame: can.Message) -> str | None:
        """Check and decode one received frame; the message name if accepted, else ``None``."""
        counters = self.counters
        if frame.is_error_frame:
            counters.error_frame += 1
            return None
        if frame.is_remote_frame:
            counters.remote_frame += 1
            return None
        if frame.is_fd:
            counters.fd_frame += 1
            return None
        frame_id = frame.arbitration_id
        if frame.is_extended_id:
            compiled = self._rx_extended.get(frame_id)
            other_length_known = frame_id in self._rx_standard
        else:
            compiled = self._rx_standard.get(frame_id)
            other_length_known = frame_id in self._rx_extended
        if compiled is None:
            if other_length_known:
                counters.id_type_mismatch += 1
            else:
                counters.unknown_id += 1
            return None
        data = frame.data
        length = compiled.length
        if data is None or frame.dlc != length or len(data) != length:
            counters.wrong_length += 1
            return None
        crc_index = compiled.crc_byte_index
        if crc_index is not None and data[crc_index] != e2e_crc(data, crc_index, compiled.data_id):
            counters.bad_crc += 1
            return None
        try:
            raw = compiled.packer.unpack(data)
        except Exception:  # a frame past the length and CRC checks still must not stop the loop
            counters.undecodable += 1
            return None
        counter_position = compiled.counter_position
        if counter_position is not None:
            # check_alive_counter, inline: the first frame (no reference) is accepted.
            counter = int(raw[counter_position])
            last_counter = compiled.rx_last_counter
            jump = False
            if last_counter is not None:
                delta = (counter - last_counter) % compiled.counter_modulo
                if delta == 0:
                    counters.stale_counter += 1
                    return None
                jump = delta > self.max_counter_jump
            # An authentic frame moves the reference, even a jumping one: the sender re-syncs.
            compiled.rx_last_counter = counter
            if jump:
                counters.counter_jump += 1
                return None
        decoded: list[float] = []
        for position, is_float, minimum, maximum, raw_min, raw_max, scale, offset in compiled.rx_checks:
            value = raw[position]
            if is_float:
                # NaN fails both comparisons and is rejected with the rest.
                if not minimum <= value <= maximum:
                    counters.out_of_range += 1
                    return None
                decoded.append(float(value))
            else:
                if not raw_min <= value <= raw_max:
                    counters.out_of_range += 1
                    return None
                decoded.append(value * scale + offset)
        received = self.received
        received_array = self.received_array
        for (canonical_name, value_index), value in zip(compiled.rx_targets, decoded, strict=True):
            received[canonical_name] = value
            received_array[value_index] = value
        counters.accepted += 1
        return compiled.name

    def decode_all(self, frames: Iterable[can.Message]) -> list[str]:
        """Decode ``frames`` in order; the names of the accepted messages."""
        accepted = []
        for frame in frames:
            name = self.decode(frame)
            if name is not None:
                accepted.append(name)
        return accepted

    def reset_sequences(self) -> None:
        """Forget the alive counters last received (after a reset, or when a sender restarts)."""
        for compiled in self._rx.values():
            compiled.rx_last_counter = None


class PlantCodec(FrameCodec):
    """The plant's side: sends the map's readings, receives its commands."""

    def __init__(self, signal_map: SignalMap, *, max_counter_jump: int | None = None) -> None:
        super().__init__(
            signal_map,
            tx_messages=signal_map.messages("readings"),
            rx_messages=signal_map.messages("commands"),
            max_counter_jump=max_counter_jump,
        )

    @property
    def reading_names(self) -> tuple[str, ...]:
        return self.tx_names

    @property
    def command_names(self) -> tuple[str, ...]:
        return self.rx_names

    @property
    def commands(self) -> dict[str, float]:
        """The last accepted command values by canonical name (DBC start values before any)."""
        return self.received

    def encode_readings(
        self, readings: Values, message_names: Iterable[str] | None = None, timestamp: float = 0.0
    ) -> list[can.Message]:
        return self.encode(readings, message_names, timestamp)

    def decode_command(self, frame: can.Message) -> str | None:
        return self.decode(frame)


class ControllerCodec(FrameCodec):
    """A controller's side: sends the commands its node sends, receives readings and setpoints."""

    def __init__(
        self,
        signal_map: SignalMap,
        *,
        node: str = "Controller",
        max_counter_jump: int | None = None,
    ) -> None:
        commands = signal_map.messages("commands")
        own = tuple(n for n in commands if node in signal_map.dbc.message(n).senders)
        super().__init__(
            signal_map,
            tx_messages=own or commands,
            rx_messages=(*signal_map.messages("readings"), *signal_map.messages("setpoints")),
            max_counter_jump=max_counter_jump,
        )

    @property
    def command_names(self) -> tuple[str, ...]:
        return self.tx_names

    @property
    def reading_names(self) -> tuple[str, ...]:
        return self.rx_names

    @property
    def readings(self) -> dict[str, float]:
        """The last accepted readings (and setpoints) by canonical name."""
        return self.received

    def encode_commands(
        self, commands: Values, message_names: Iterable[str] | None = None, timestamp: float = 0.0
    ) -> list[can.Message]:
        return self.encode(commands, message_names, timestamp)

    def decode_reading(self, frame: can.Message) -> str | None:
        return self.decode(frame)
