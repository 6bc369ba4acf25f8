"""Raw signal values <-> payload bytes of one message, compiled once per message.

cantools packs any layout but costs a few microseconds per call through dicts and generic code.
For the common case, every signal in Intel (little-endian) byte order, a payload is one
little-endian integer and each signal a bit field of it::

    word = int.from_bytes(payload, "little")
    raw  = (word >> start) & (2**length - 1)        # two's complement if the signal is signed

so packing is a handful of shifts. A message with any Motorola (big-endian) signal, or a
multiplexed one, goes through cantools instead; both packers take and give raw values in the
order of ``message.signals`` (integers, or floats for IEEE float signals).
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Protocol, cast

from cantools.database.can import Message


class Packer(Protocol):
    """Packs and unpacks the raw values of one message, in the order of ``message.signals``."""

    def pack(self, raw_values: Sequence[int | float]) -> bytearray: ...

    def unpack(self, payload: bytes | bytearray) -> list[int | float]: ...


class IntelPacker:
    """Bit-field packing for messages whose signals are all little-endian and not multiplexed."""

    def __init__(self, message: Message) -> None:
        self.length = int(message.length)
        fields = []
        for signal in message.signals:
            if signal.byte_order != "little_endian" or signal.is_multiplexer or signal.multiplexer_ids:
                raise ValueError(f"{message.name}.{signal.name} is not a plain Intel signal")
            if signal.is_float and signal.length not in (32, 64):
                raise ValueError(f"{message.name}.{signal.name}: float of {signal.length} bits")
            fields.append(
                (
                    int(signal.start),
                    (1 << signal.length) - 1,
                    bool(signal.is_signed),
                    1 << (signal.length - 1),
                    1 << signal.length,
                    # struct format of an IEEE float signal, "" for an integer one
                    ("<f" if signal.length == 32 else "<d") if signal.is_float else "",
                    ("<I" if signal.length == 32 else "<Q") if signal.is_float else "",
                )
            )
        self._fields = tuple(fields)
        # pack/unpack are generated per message (one expression of shifts and masks, no loop):
        # the arithmetic of _pack_fields/_unpack_fields (the reference), a few times faster.
        self.pack: Callable[[Sequence[int | float]], bytearray]
        self.unpack: Callable[[bytes | bytearray], list[int | float]]
        self.pack, self.unpack = _compile_intel(self.length, self._fields)


_Field = tuple[int, int, bool, int, int, str, str]


def _pack_fields(length: int, fields: Sequence[_Field], raw_values: Sequence[int | float]) -> bytearray:
    word = 0
    for (start, mask, _signed, _half, _full, float_fmt, int_fmt), raw in zip(fields, raw_values, strict=True):
        if float_fmt:
            word |= struct.unpack(int_fmt, struct.pack(float_fmt, raw))[0] << start
            continue
        # The mask turns a negative value into its two's complement within the field.
        word |= (int(raw) & mask) << start
    return bytearray(word.to_bytes(length, "little"))


def _unpack_fields(fields: Sequence[_Field], payload: bytes | bytearray) -> list[int | float]:
    word = int.from_bytes(payload, "little")
    raw_values: list[int | float] = []
    for start, mask, signed, half, full, float_fmt, int_fmt in fields:
        bits = (word >> start) & mask
        if float_fmt:
            raw_values.append(struct.unpack(float_fmt, struct.pack(int_fmt, bits))[0])
        elif signed and bits >= half:
            raw_values.append(bits - full)
        else:
            raw_values.append(bits)
    return raw_values


def _float_bits(float_fmt: str, int_fmt: str, raw: float) -> int:
    return int(struct.unpack(int_fmt, struct.pack(float_fmt, raw))[0])


def _bits_float(float_fmt: str, int_fmt: str, bits: int) -> float:
    return float(struct.unpack(float_fmt, struct.pack(int_fmt, bits))[0])


def _compile_intel(
    length: int, fields: Sequence[_Field]
) -> tuple[Callable[[Sequence[int | float]], bytearray], Callable[[bytes | bytearray], list[int | float]]]:
    """pack and unpack of one message as generated functions; the code is built from integers and
    fixed format strings only."""
    names = [f"r{i}" for i in range(len(fields))]
    pack_terms = []
    unpack_terms = []
    for name, (start, mask, signed, half, _full, float_fmt, int_fmt) in zip(names, fields, strict=True):
        if float_fmt:
            pack_terms.append(f"(_float_bits({float_fmt!r}, {int_fmt!r}, {name}) << {start})")
            unpack_terms.append(f"_bits_float({float_fmt!r}, {int_fmt!r}, (word >> {start}) & {mask})")
        else:
            pack_terms.append(f"((int({name}) & {mask}) << {start})")
            if signed:
                # Two's complement: (bits ^ half) - half is bits - full when the top bit is set.
                unpack_terms.append(f"((((word >> {start}) & {mask}) ^ {half}) - {half})")
            else:
                unpack_terms.append(f"((word >> {start}) & {mask})")
    if names:
        unpack_values = f"    {', '.join(names)}{',' if len(names) == 1 else ''} = raw_values\n"
        word = " | ".join(pack_terms)
    else:
        unpack_values = "    if len(raw_values):\n        raise ValueError('no signals to pack')\n"
        word = "0"
    source = (
        "def pack(raw_values):\n"
        f"{unpack_values}"
        f"    return bytearray(({word}).to_bytes({length}, 'little'))\n"
        "def unpack(payload):\n"
        "    word = int.from_bytes(payload, 'little')\n"
        f"    return [{', '.join(unpack_terms)}]\n"
    )
    namespace: dict[str, Any] = {"_float_bits": _float_bits, "_bits_float": _bits_float}
    exec(compile(source, "<hil_plant.bus.packing>", "exec"), namespace)
    return namespace["pack"], namespace["unpack"]


class CantoolsPacker:
    """Any layout cantools can encode, through its raw (unscaled) encode and decode."""

    def __init__(self, message: Message) -> None:
        self._message = message
        self._names = tuple(signal.name for signal in message.signals)

    def pack(self, raw_values: Sequence[int | float]) -> bytearray:
        data = dict(zip(self._names, raw_values, strict=True))
        return bytearray(self._message.encode(data, scaling=False, padding=False, strict=False))

    def unpack(self, payload: bytes | bytearray) -> list[int | float]:
        decoded = self._message.decode(bytes(payload), decode_choices=False, scaling=False)
        signal_values = cast(Mapping[str, int | float], decoded)
        return [signal_values[name] for name in self._names]


def compile_packer(message: Message) -> Packer:
    """The fastest packer that handles ``message``."""
    try:
        return IntelPacker(message)
    except ValueError:
        return CantoolsPacker(message)
