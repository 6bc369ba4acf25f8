"""Load a DBC file once, and what follows from it alone: cycle times, plant scope, bus load.

``load_dbc`` parses with cantools in strict mode (overlapping signals, signals outside their frame
and similar mistakes are errors) and re-raises every failure as ``DbcError("<file>", "<what>")``.
The loaded ``Dbc`` is handed to the signal map and the codec; nothing re-parses it later.

Message attributes hil_plant reads (all optional, so a foreign DBC still loads):

``GenMsgCycleTime``  cycle time in ms; absent or 0 means the message is sent on event only.
``E2EDataId``        the 16-bit data ID of the E2E CRC (``hil_plant.bus.e2e``); default: frame ID.
``HilPlant``         ENUM ``shared`` or a rig's name (``hst``, ``cylinder``, ``mts_press`` in the shipped
                     DBC): the plant whose schedule the message is in; absent means ``shared``
                     (on the bus whichever plant runs).

Bus load
--------
A classic CAN data frame with ``n`` data bytes has ``47 + 8 n`` bits with a standard (11-bit) ID
and ``67 + 8 n`` with an extended (29-bit) ID, counting SOF, arbitration, control, data, CRC,
delimiters, ACK, EOF and the 3-bit interframe space. Bit stuffing inserts one bit after five equal
bits in the span from SOF to the end of the CRC field (``34 + 8 n`` bits standard, ``54 + 8 n``
extended). The worst case used here is the standard bound of Davis, Burns, Bril and Lukkien (2007,
"Controller Area Network (CAN) schedulability analysis: refuted, revisited and revised"):
``floor((34 + 8 n - 1) / 4)`` stuff bits standard and ``floor((54 + 8 n - 1) / 4)`` extended. An
8-byte standard frame is then 135 bits (111 without stuffing), an extended one 160 (131).

A message's rate is ``1000 / GenMsgCycleTime`` frames/s. The plant transmits from its fixed-rate
loop, so a message the plant node sends can go no faster than the loop rate; messages from other
nodes keep their own cycle. Event messages add nothing to the figure and are listed as such.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import cantools
from cantools.database.can import Database, Message

from hil_plant.errors import DbcError
from hil_plant.shipped import shipped_file

#: The plant emulator's node in ``hil_plant.dbc``; its messages go no faster than the loop.
PLANT_NODE = "Plant"
#: Values of the ``HilPlant`` message attribute.
PLANT_SCOPE_SHARED = "shared"

Stuffing = Literal["worst", "none"]


def default_dbc_path() -> Path:
    """The shipped ``dbc/hil_plant.dbc``: the source tree's, else the installed one (hil_plant.shipped)."""
    return shipped_file("dbc", "hil_plant.dbc")


@dataclass(frozen=True)
class Dbc:
    """A DBC file loaded once: the cantools database and the file it came from."""

    path: str
    database: Database

    @property
    def messages(self) -> list[Message]:
        return list(self.database.messages)

    def message(self, name: str) -> Message:
        """The message called ``name``; ``DbcError`` naming the file when there is none."""
        try:
            return self.database.get_message_by_name(name)
        except KeyError:
            raise DbcError(self.path, f"no message named {name!r}") from None


def load_dbc(path: str | Path | None = None) -> Dbc:
    """Parse ``path`` (default: ``default_dbc_path()``) with cantools, strict, as a CAN DBC."""
    dbc_path = Path(path) if path is not None else default_dbc_path()
    where = str(dbc_path)
    if not dbc_path.is_file():
        raise DbcError(where, "no such file" if not dbc_path.exists() else "not a file")
    try:
        database = cantools.database.load_file(
            dbc_path, database_format="dbc", strict=True, prune_choices=False
        )
    except Exception as err:  # cantools raises many kinds: parse, value, key, unicode errors
        what = " ".join(str(err).split()) or type(err).__name__
        raise DbcError(where, f"cannot load DBC: {what}") from err
    if not isinstance(database, Database):
        raise DbcError(where, "not a CAN database")
    if not database.messages:
        raise DbcError(where, "the DBC defines no messages")
    return Dbc(path=where, database=database)


def _message_attribute(message: Message, name: str) -> Any:
    """A message attribute's value, or ``None`` when neither set nor defaulted."""
    dbc_specifics = message.dbc
    if dbc_specifics is not None and name in dbc_specifics.attributes:
        attribute = dbc_specifics.attributes[name]
        definition = attribute.definition
        if definition.type_name == "ENUM" and isinstance(attribute.value, int):
            return definition.choices[attribute.value]
        return attribute.value
    return None


def cycle_time_ms(message: Message) -> float | None:
    """``GenMsgCycleTime`` in ms, or ``None`` for an event message."""
    cycle = message.cycle_time
    return float(cycle) if cycle else None


def e2e_data_id(message: Message) -> int:
    """The E2E data ID: attribute ``E2EDataId`` where set to non-zero, else the frame ID."""
    value = _message_attribute(message, "E2EDataId")
    data_id = int(value) if value else int(message.frame_id)
    return data_id & 0xFFFF


def plant_scope(message: Message) -> str:
    """The ``HilPlant`` attribute: ``shared`` or the name of the rig the message belongs to."""
    value = _message_attribute(message, "HilPlant")
    return str(value) if value else PLANT_SCOPE_SHARED


def plant_names(dbc: Dbc) -> list[str]:
    """The plants that own at least one message, in first-seen order."""
    names: list[str] = []
    for message in dbc.database.messages:
        scope = plant_scope(message)
        if scope != PLANT_SCOPE_SHARED and scope not in names:
            names.append(scope)
    return names


def messages_of_plant(dbc: Dbc, plant: str | None) -> list[Message]:
    """The messages on the bus while ``plant`` runs: its own and the shared ones (all if None)."""
    if plant is None:
        return list(dbc.database.messages)
    return [m for m in dbc.database.messages if plant_scope(m) in (plant, PLANT_SCOPE_SHARED)]


def frame_bits(data_bytes: int, *, extended_id: bool = False, stuffing: Stuffing = "worst") -> int:
    """Bits on the wire for one classic CAN data frame, interframe space included."""
    if not 0 <= data_bytes <= 8:
        raise ValueError(f"a classic CAN frame has 0..8 data bytes, not {data_bytes}")
    fixed_bits = 67 if extended_id else 47
    stuffable_bits = (54 if extended_id else 34) + 8 * data_bytes
    stuff_bits = (stuffable_bits - 1) // 4 if stuffing == "worst" else 0
    return fixed_bits + 8 * data_bytes + stuff_bits


@dataclass(frozen=True)
class MessageLoad:
    """One message's share of the bus."""

    name: str
    frame_id: int
    sender: str
    cycle_time_ms: float | None
    frames_per_s: float
    bits_per_frame: int
    bits_per_s: float
    load_pct: float

    def as_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "frame_id": self.frame_id,
            "sender": self.sender,
            "cycle_time_ms": self.cycle_time_ms,
            "frames_per_s": self.frames_per_s,
            "bits_per_frame": self.bits_per_frame,
            "bits_per_s": self.bits_per_s,
            "load_pct": self.load_pct,
        }


@dataclass(frozen=True)
class BusLoad:
    """The bus load of a set of messages at a bitrate and loop rate."""

    bitrate_bit_s: float
    loop_rate_hz: float
    stuffing: Stuffing
    plant: str | None
    messages: tuple[MessageLoad, ...]

    @property
    def frames_per_s(self) -> float:
        return sum(m.frames_per_s for m in self.messages)

    @property
    def bits_per_s(self) -> float:
        return sum(m.bits_per_s for m in self.messages)

    @property
    def load_pct(self) -> float:
        return 100.0 * self.bits_per_s / self.bitrate_bit_s

    @property
    def event_messages(self) -> tuple[str, ...]:
        return tuple(m.name for m in self.messages if m.cycle_time_ms is None)

    def as_dict(self) -> dict[str, Any]:
        return {
            "plant": self.plant,
            "bitrate_bit_s": self.bitrate_bit_s,
            "loop_rate_hz": self.loop_rate_hz,
            "stuffing": self.stuffing,
            "frames_per_s": self.frames_per_s,
            "bits_per_s": self.bits_per_s,
            "load_pct": self.load_pct,
            "event_messages": list(self.event_messages),
            "messages": [m.as_dict() for m in self.messages],
        }


def message_rate_hz(message: Message, loop_rate_hz: float, plant_node: str = PLANT_NODE) -> float:
    """Frames/s of ``message``: by its cycle time, capped at the loop rate if the plant sends it."""
    cycle_ms = cycle_time_ms(message)
    if cycle_ms is None:
        return 0.0
    rate_hz = 1000.0 / cycle_ms
    if plant_node in message.senders:
        rate_hz = min(rate_hz, loop_rate_hz)
    return rate_hz


def bus_load(
    messages: Sequence[Message] | Collection[Message],
    bitrate_bit_s: float,
    *,
    loop_rate_hz: float = 1000.0,
    stuffing: Stuffing = "worst",
    plant: str | None = None,
    plant_node: str = PLANT_NODE,
) -> BusLoad:
    """The load ``messages`` put on a bus of ``bitrate_bit_s`` when the plant loop runs at
    ``loop_rate_hz``. ``plant`` only labels the result."""
    if bitrate_bit_s <= 0:
        raise ValueError(f"bitrate must be positive, not {bitrate_bit_s}")
    if loop_rate_hz <= 0:
        raise ValueError(f"loop rate must be positive, not {loop_rate_hz}")
    loads = []
    for message in messages:
        frames_per_s = message_rate_hz(message, loop_rate_hz, plant_node)
        # A DBC may declare more than 8 bytes (CAN FD); the classic figure is capped at 8.
        bits = frame_bits(
            min(int(message.length), 8),
            extended_id=bool(message.is_extended_frame),
            stuffing=stuffing,
        )
        bits_per_s = frames_per_s * bits
        loads.append(
            MessageLoad(
                name=message.name,
                frame_id=int(message.frame_id),
                sender=",".join(message.senders),
                cycle_time_ms=cycle_time_ms(message),
                frames_per_s=frames_per_s,
                bits_per_frame=bits,
                bits_per_s=bits_per_s,
                load_pct=100.0 * bits_per_s / bitrate_bit_s,
            )
        )
    return BusLoad(
        bitrate_bit_s=float(bitrate_bit_s),
        loop_rate_hz=float(loop_rate_hz),
        stuffing=stuffing,
        plant=plant,
        messages=tuple(loads),
    )


def plant_bus_loads(
    dbc: Dbc,
    bitrate_bit_s: float,
    *,
    loop_rate_hz: float = 1000.0,
    stuffing: Stuffing = "worst",
    plants: Sequence[str] | None = None,
) -> list[BusLoad]:
    """The bus load while each plant runs (its messages and the shared ones).

    A DBC without ``HilPlant`` attributes gives one figure for all its messages (``plant=None``).
    """
    names = list(plants) if plants is not None else plant_names(dbc)
    if not names:
        return [bus_load(dbc.messages, bitrate_bit_s, loop_rate_hz=loop_rate_hz, stuffing=stuffing)]
    return [
        bus_load(
            messages_of_plant(dbc, name),
            bitrate_bit_s,
            loop_rate_hz=loop_rate_hz,
            stuffing=stuffing,
            plant=name,
        )
        for name in names
    ]
