"""Bus faults: frames of one DBC message go wrong between the bus and the codec.

The target is a message of the plant's signal map. One the plant receives (the valve command, the
bench's load setpoint, PlantControl, FaultTrigger) is faulted in ``on_rx_frames``, before the
codec's E2E and range checks, so the plant's own supervision sees the fault; one the plant sends
(feedback, status) in ``on_tx_frames``, after encoding, so the controller under test sees it. The
frame log keeps what was on the bus: received frames as they arrived, sent frames as faulted.

===============  ====================================  ==========================================
kind             parameters                            effect on the target's frames
===============  ====================================  ==========================================
drop             [probability = 1], [burst_frames = 1] each frame lost with that probability; a
                                                       loss takes burst_frames frames in a row
silent           -                                     every frame lost: the message falls silent
delay            frames (loop frames)                  each frame passed on that many frames late
reorder          -                                     each pair of frames swapped
corrupt          [bits = 1], [probability = 1]         that many random payload bits flipped; the
                                                       CRC is left alone, so the E2E check fails
counter_freeze   -                                     alive counter held at its value when the
                                                       fault began, CRC recomputed: stale frames
counter_jump     [step = 5]                            alive counter shifted by step (mod 16),
                                                       CRC recomputed: one jump, then in sequence
wrong_checksum   [crc_xor = 0xFF]                      CRC byte XORed with crc_xor
dlc              dlc (0..8)                            DLC changed; the payload cut or zero-padded
babble           rate_hz, [data | values],             a babbling node: extra frames with the
                 [direction = rx | tx]                 target's ID at rate_hz. ``data``: a fixed
                                                       payload (hex; default zeros, which fail the
                                                       CRC); ``values``: canonical values encoded
                                                       with a valid CRC and the babbler's own alive
                                                       counter (a second sender on the same ID).
                                                       The target may also be a bare frame ID
                                                       (``0x05``) that the DBC does not know.
===============  ====================================  ==========================================

Random choices come from the entry's generator (the script's seed), so a simulated run gives the
same frames every time. Frames a fault still holds when it ends (delay, reorder) are passed on in
the next frame of their direction; a plant reset drops them.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any, ClassVar

import can

from hil_plant.bus.codec import FrameCodec
from hil_plant.bus.e2e import e2e_crc
from hil_plant.faults.base import (
    HOOK_RX,
    HOOK_TX,
    BuildContext,
    EntrySection,
    FaultFrame,
    FaultKind,
    Param,
    Target,
)

__all__ = [
    "Babble",
    "ChangeDlc",
    "CorruptBits",
    "CounterFreeze",
    "CounterJump",
    "DelayFrames",
    "DropFrames",
    "ReorderFrames",
    "Silent",
    "WrongChecksum",
]

#: At most this many babble frames go into one loop frame (a catch-up after a long stall must not
#: flood the decoder with seconds' worth at once).
MAX_BABBLE_FRAMES_PER_LOOP_FRAME = 100
MAX_BABBLE_RATE_HZ = 100_000.0


def copy_frame(
    message: can.Message, data: bytes | bytearray | None = None, dlc: int | None = None
) -> can.Message:
    """A new frame like ``message``: received frames are logged as they came, so never edit one."""
    payload = bytearray(message.data if data is None else data)
    return can.Message(
        timestamp=message.timestamp,
        arbitration_id=message.arbitration_id,
        is_extended_id=message.is_extended_id,
        is_remote_frame=message.is_remote_frame,
        is_error_frame=message.is_error_frame,
        dlc=len(payload) if dlc is None else dlc,
        data=payload,
        is_rx=message.is_rx,
        channel=message.channel,
        check=False,
    )


class BusKind(FaultKind):
    """A fault on the frames of one message, in the direction the plant handles it."""

    FAMILY = "bus"

    @classmethod
    def hooks_for(cls, target: Target) -> frozenset[str]:
        return frozenset({HOOK_RX if target.direction == "rx" else HOOK_TX})

    def __init__(
        self, target: Target, values: dict[str, float], entry: EntrySection, ctx: BuildContext
    ) -> None:
        super().__init__(target, values, entry, ctx)
        self.frame_id = target.frame_id
        self.is_extended_id = target.is_extended_id
        self.direction = target.direction
        self._crc_index: int | None = None
        self._data_id = 0
        self._counter_start: int | None = None
        self._counter_modulo = 16
        if target.role == "message":
            signal_map = ctx.signal_map
            layout = signal_map.e2e_layouts[target.name]
            self._crc_index = layout.crc_byte_index
            self._data_id = layout.data_id
            if layout.counter_signal is not None:
                message = signal_map.dbc.message(target.name)
                counter = message.get_signal_by_name(layout.counter_signal)
                if counter.byte_order == "little_endian":
                    self._counter_start = int(counter.start)
                    self._counter_modulo = layout.counter_modulo

    @classmethod
    def resolve_target(cls, text: str, ctx: BuildContext) -> Target:
        return ctx.message(text)

    def matches(self, message: can.Message) -> bool:
        return message.arbitration_id == self.frame_id and message.is_extended_id == self.is_extended_id

    def apply_rx(self, frames: list[can.Message], frame: FaultFrame) -> list[can.Message]:
        return self.apply_frames(frames, frame)

    def apply_tx(self, frames: list[can.Message], frame: FaultFrame) -> list[can.Message]:
        return self.apply_frames(frames, frame)

    def apply_frames(self, frames: list[can.Message], frame: FaultFrame) -> list[can.Message]:
        """Default: each matching frame through ``one``; None drops it."""
        if not any(self.matches(message) for message in frames):
            return frames
        out: list[can.Message] = []
        for message in frames:
            if not self.matches(message):
                out.append(message)
                continue
            faulted = self.one(message, frame)
            if faulted is not message:
                self.affected += 1
            if faulted is not None:
                out.append(faulted)
        return out

    def one(self, message: can.Message, frame: FaultFrame) -> can.Message | None:
        return message

    def describe(self) -> dict[str, Any]:
        return {**super().describe(), "frame_id": f"0x{self.frame_id:X}", "direction": self.direction}

    # -------------------------------------------------------------------------- E2E fields

    def counter_of(self, data: bytes | bytearray) -> int | None:
        if self._counter_start is None:
            return None
        word = int.from_bytes(data, "little")
        return (word >> self._counter_start) % self._counter_modulo

    def with_counter(self, data: bytes | bytearray, counter: int) -> bytearray:
        """``data`` with its alive counter replaced and the CRC made valid again."""
        payload = bytearray(data)
        if self._counter_start is None:
            return payload
        bits = self._counter_modulo.bit_length() - 1
        mask = ((1 << bits) - 1) << self._counter_start
        word = int.from_bytes(payload, "little")
        word = (word & ~mask) | ((counter % self._counter_modulo) << self._counter_start)
        payload = bytearray(word.to_bytes(len(payload), "little"))
        if self._crc_index is not None and self._crc_index < len(payload):
            payload[self._crc_index] = e2e_crc(payload, self._crc_index, self._data_id)
        return payload


class DropFrames(BusKind):
    NAME = "drop"
    SUMMARY = "frames lost, at random or in bursts"
    PARAMS: ClassVar[dict[str, Param]] = {
        "probability": Param(default=1.0, low=0.0, high=1.0),
        "burst_frames": Param(default=1.0, low=1.0, high=1.0e6, integer=True),
    }
    BENCH_PARAM = "probability"

    def __init__(
        self, target: Target, values: dict[str, float], entry: EntrySection, ctx: BuildContext
    ) -> None:
        super().__init__(target, values, entry, ctx)
        self._burst_left = 0

    def start(self, frame: FaultFrame) -> None:
        self._burst_left = 0

    def reset(self) -> None:
        self._burst_left = 0

    def one(self, message: can.Message, frame: FaultFrame) -> can.Message | None:
        if self._burst_left > 0:
            self._burst_left -= 1
            return None
        probability = self.values["probability"]
        if probability >= 1.0 or frame.rng.random() < probability:
            self._burst_left = int(self.values["burst_frames"]) - 1
            return None
        return message


class Silent(BusKind):
    NAME = "silent"
    SUMMARY = "the message falls silent"

    def one(self, message: can.Message, frame: FaultFrame) -> can.Message | None:
        return None


class DelayFrames(BusKind):
    NAME = "delay"
    SUMMARY = "frames passed on a number of loop frames late"
    PARAMS: ClassVar[dict[str, Param]] = {
        "frames": Param(required=True, low=1.0, high=10_000.0, integer=True, help="loop frames")
    }
    BENCH_PARAM = "frames"

    def __init__(
        self, target: Target, values: dict[str, float], entry: EntrySection, ctx: BuildContext
    ) -> None:
        super().__init__(target, values, entry, ctx)
        self._queue: deque[tuple[int, can.Message]] = deque()

    def apply_frames(self, frames: list[can.Message], frame: FaultFrame) -> list[can.Message]:
        due_index = frame.index + int(self.values["frames"])
        released: list[can.Message] = []
        queue = self._queue
        while queue and queue[0][0] <= frame.index:
            released.append(queue.popleft()[1])
        kept: list[can.Message] = []
        for message in frames:
            if self.matches(message):
                queue.append((due_index, message))
                self.affected += 1
            else:
                kept.append(message)
        # The late frames are older than this frame's: they go first.
        return released + kept if released else kept

    def stop(self) -> list[can.Message]:
        held = [message for _, message in self._queue]
        self._queue.clear()
        return held

    def reset(self) -> None:
        self._queue.clear()


class ReorderFrames(BusKind):
    NAME = "reorder"
    SUMMARY = "consecutive frames swapped"

    def __init__(
        self, target: Target, values: dict[str, float], entry: EntrySection, ctx: BuildContext
    ) -> None:
        super().__init__(target, values, entry, ctx)
        self._held: can.Message | None = None

    def apply_frames(self, frames: list[can.Message], frame: FaultFrame) -> list[can.Message]:
        if not any(self.matches(message) for message in frames):
            return frames
        out: list[can.Message] = []
        for message in frames:
            if not self.matches(message):
                out.append(message)
            elif self._held is None:
                self._held = message  # wait for its successor
                self.affected += 1
            else:
                out.append(message)
                out.append(self._held)
                self._held = None
        return out

    def stop(self) -> list[can.Message]:
        held = [self._held] if self._held is not None else []
        self._held = None
        return held

    def reset(self) -> None:
        self._held = None


class CorruptBits(BusKind):
    NAME = "corrupt"
    SUMMARY = "random payload bits flipped (the CRC then fails)"
    PARAMS: ClassVar[dict[str, Param]] = {
        "bits": Param(default=1.0, low=1.0, high=64.0, integer=True),
        "probability": Param(default=1.0, low=0.0, high=1.0),
    }
    BENCH_PARAM = "probability"

    def one(self, message: can.Message, frame: FaultFrame) -> can.Message | None:
        probability = self.values["probability"]
        if probability < 1.0 and frame.rng.random() >= probability:
            return message
        data = bytearray(message.data)
        n_bits = len(data) * 8
        if n_bits == 0:
            return message
        count = min(int(self.values["bits"]), n_bits)
        for position in frame.rng.choice(n_bits, size=count, replace=False):
            data[int(position) // 8] ^= 1 << (int(position) % 8)
        return copy_frame(message, data)


class CounterFreeze(BusKind):
    NAME = "counter_freeze"
    SUMMARY = "alive counter frozen (CRC kept valid)"

    def __init__(
        self, target: Target, values: dict[str, float], entry: EntrySection, ctx: BuildContext
    ) -> None:
        super().__init__(target, values, entry, ctx)
        if self._counter_start is None:
            raise entry.error("target", f"{target.text} has no alive counter to freeze")
        self._frozen: int | None = None

    def start(self, frame: FaultFrame) -> None:
        self._frozen = None

    def reset(self) -> None:
        self._frozen = None

    def one(self, message: can.Message, frame: FaultFrame) -> can.Message | None:
        counter = self.counter_of(message.data)
        if counter is None:
            return message
        if self._frozen is None:
            self._frozen = counter  # the first frame goes out as it is; the ones after repeat it
            return message
        return copy_frame(message, self.with_counter(message.data, self._frozen))


class CounterJump(BusKind):
    NAME = "counter_jump"
    SUMMARY = "alive counter jumps (CRC kept valid)"
    PARAMS: ClassVar[dict[str, Param]] = {"step": Param(default=5.0, low=1.0, high=255.0, integer=True)}
    BENCH_PARAM = "step"

    def __init__(
        self, target: Target, values: dict[str, float], entry: EntrySection, ctx: BuildContext
    ) -> None:
        super().__init__(target, values, entry, ctx)
        if self._counter_start is None:
            raise entry.error("target", f"{target.text} has no alive counter")
        if int(values["step"]) % self._counter_modulo == 0:
            raise entry.error(
                "step", f"a step of {int(values['step'])} is no jump modulo {self._counter_modulo}"
            )

    def one(self, message: can.Message, frame: FaultFrame) -> can.Message | None:
        counter = self.counter_of(message.data)
        if counter is None:
            return message
        return copy_frame(message, self.with_counter(message.data, counter + int(self.values["step"])))


class WrongChecksum(BusKind):
    NAME = "wrong_checksum"
    SUMMARY = "CRC byte wrong"
    PARAMS: ClassVar[dict[str, Param]] = {"crc_xor": Param(default=255.0, low=1.0, high=255.0, integer=True)}

    def __init__(
        self, target: Target, values: dict[str, float], entry: EntrySection, ctx: BuildContext
    ) -> None:
        super().__init__(target, values, entry, ctx)
        if self._crc_index is None:
            raise entry.error("target", f"{target.text} has no E2E CRC")

    def one(self, message: can.Message, frame: FaultFrame) -> can.Message | None:
        data = bytearray(message.data)
        index = self._crc_index
        if index is None or index >= len(data):
            return message
        data[index] ^= int(self.values["crc_xor"])
        return copy_frame(message, data)


class ChangeDlc(BusKind):
    NAME = "dlc"
    SUMMARY = "data length code changed"
    PARAMS: ClassVar[dict[str, Param]] = {"dlc": Param(required=True, low=0.0, high=8.0, integer=True)}
    BENCH_PARAM = "dlc"

    def __init__(
        self, target: Target, values: dict[str, float], entry: EntrySection, ctx: BuildContext
    ) -> None:
        super().__init__(target, values, entry, ctx)
        if int(values["dlc"]) == target.length:
            raise entry.error(
                "dlc", f"{int(values['dlc'])} is the DBC length of {target.text}: nothing changes"
            )

    def one(self, message: can.Message, frame: FaultFrame) -> can.Message | None:
        dlc = int(self.values["dlc"])
        data = bytes(message.data)[:dlc].ljust(dlc, b"\x00")
        return copy_frame(message, data, dlc)


def _parse_frame_id(text: str) -> int | None:
    try:
        value = int(text, 0)
    except ValueError:
        return None
    return value


class Babble(BusKind):
    """A babbling node: frames with the target's ID at a fixed rate, into the plant's RX or TX."""

    NAME = "babble"
    SUMMARY = "a babbling node floods an ID at a rate"
    PARAMS: ClassVar[dict[str, Param]] = {
        "rate_hz": Param(
            required=True, low=0.0, low_inclusive=False, high=MAX_BABBLE_RATE_HZ, help="frames/s"
        )
    }
    EXTRA_KEYS: ClassVar[frozenset[str]] = frozenset({"data", "values", "direction"})
    BENCH_PARAM = "rate_hz"

    @classmethod
    def resolve_target(cls, text: str, ctx: BuildContext) -> Target:
        frame_id = _parse_frame_id(text)
        if frame_id is None:
            return ctx.message(text)
        if not 0 <= frame_id <= 0x1FFFFFFF:
            raise ValueError(f"frame ID {text} is outside 0..0x1FFFFFFF")
        extended = frame_id > 0x7FF
        for message in ctx.signal_map.dbc.messages:
            if int(message.frame_id) == frame_id and bool(message.is_extended_frame) == extended:
                try:
                    return ctx.message(message.name)
                except ValueError:
                    break  # a DBC message the plant ignores: babble it as a bare ID
        return Target(text, "frame_id", text, frame_id=frame_id, is_extended_id=extended, direction="rx")

    def __init__(
        self, target: Target, values: dict[str, float], entry: EntrySection, ctx: BuildContext
    ) -> None:
        super().__init__(target, values, entry, ctx)
        direction = entry.string("direction", target.direction or "rx", choices=("rx", "tx"))
        self.direction = direction
        self.hooks = frozenset({HOOK_RX if direction == "rx" else HOOK_TX})
        if "data" in entry.data and "values" in entry.data:
            raise entry.error("values", "give data or values, not both")
        self._codec: FrameCodec | None = None
        self._data = bytes(target.length)
        if "data" in entry.data:
            raw = entry.data["data"]
            try:
                data = bytes.fromhex(str(raw).replace(" ", "").removeprefix("0x"))
            except ValueError:
                raise entry.error("data", f"must be hex bytes such as '00 11 22', got {raw!r}") from None
            if len(data) > 8:
                raise entry.error("data", f"{len(data)} bytes: a classic CAN frame carries at most 8")
            self._data = data
        if "values" in entry.data:
            if target.role != "message":
                raise entry.error("values", "encoding values needs a DBC message as the target")
            self._codec = self._values_codec(entry, ctx, target)
        self._emitted = 0

    def _values_codec(self, entry: EntrySection, ctx: BuildContext, target: Target) -> FrameCodec:
        raw = entry.data["values"]
        if not isinstance(raw, dict):
            raise entry.error("values", "must map canonical names to numbers")
        signal_map = ctx.signal_map
        names = [ref.canonical_name for ref in signal_map.signals_of_message(target.name)]
        babble_values: dict[str, float] = {}
        for name, value in raw.items():
            if name not in names:
                raise entry.error(
                    f"values.{name}", f"not a signal of {target.name} (signals: {', '.join(names)})"
                )
            try:
                babble_values[name] = float(value)
            except (TypeError, ValueError):
                raise entry.error(f"values.{name}", f"must be a number, got {value!r}") from None
            if not math.isfinite(babble_values[name]):
                raise entry.error(f"values.{name}", "must be finite")
        codec = FrameCodec(signal_map, tx_messages=[target.name], rx_messages=[])
        self._babble_values = babble_values
        return codec

    def describe(self) -> dict[str, Any]:
        described = super().describe()
        described["direction"] = self.direction
        if self._codec is not None:
            described["values"] = dict(self._babble_values)
        else:
            described["data"] = self._data.hex()
        return described

    def start(self, frame: FaultFrame) -> None:
        self._emitted = 0

    def _frame(self, timestamp: float) -> can.Message:
        if self._codec is not None:
            message = self._codec.encode_message(self.target.name, self._babble_values, timestamp)
            message.is_rx = self.direction == "rx"
            return message
        return can.Message(
            timestamp=timestamp,
            arbitration_id=self.frame_id,
            is_extended_id=self.is_extended_id,
            dlc=len(self._data),
            data=self._data,
            is_rx=self.direction == "rx",
        )

    def apply_frames(self, frames: list[can.Message], frame: FaultFrame) -> list[can.Message]:
        # Frames due up to now on the grid started_s + n / rate_hz, the first at the start.
        due = math.floor(frame.elapsed_s * self.values["rate_hz"] + 1e-9) + 1
        count = min(due - self._emitted, MAX_BABBLE_FRAMES_PER_LOOP_FRAME)
        if count <= 0:
            return frames
        self._emitted = due
        timestamp = frames[-1].timestamp if frames else frame.t_s
        extra = [self._frame(timestamp) for _ in range(count)]
        self.affected += count
        return [*frames, *extra]
