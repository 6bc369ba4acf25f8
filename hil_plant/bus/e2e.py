"""End-to-end protection of a CAN frame: an 8-bit CRC and a 4-bit alive counter.

The scheme follows the layout of AUTOSAR E2E profiles 1 and 2 (CRC in one byte, counter in a nibble)
with an algorithm spelled out here so that any controller can implement it in a few lines:

CRC
    CRC-8/SAE-J1850: polynomial 0x1D, initial value 0xFF, no reflection, final XOR 0xFF
    (check value: ``crc8_sae_j1850(b"123456789") == 0x4B``). It runs over, in this order,

    1. the 16-bit data ID of the message, low byte then high byte (``hil_plant.dbc`` carries it in
       the message attribute ``E2EDataId``; without that attribute the frame ID serves),
    2. every payload byte except the CRC byte itself, in ascending byte order.

    In ``hil_plant.dbc`` the CRC is byte 0 and the CRC covers bytes 1..7. The data ID is part of
    the CRC but never sent, so a frame that lands under the wrong ID (or a sender configured for
    another message) fails the check even when its bytes are intact.

Alive counter
    Four bits (an 8-bit counter works the same modulo 256), incremented by one modulo 16 for every
    frame the sender transmits (bits 8..11 of
    ``hil_plant.dbc`` frames). The receiver computes ``delta = (new - last) mod 16``:

    * ``delta == 0``: the frame repeats the last one (a stuck sender or a replayed frame): *stale*;
    * ``1 <= delta <= max_jump``: accepted (``delta - 1`` frames were lost on the way);
    * ``delta > max_jump``: too many frames lost or out of order: *jump*. The receiver rejects the
      frame but takes its counter as the new reference, so a sender that resumes after a gap is
      accepted again from its next frame (E2E's re-synchronisation after WRONGSEQUENCE).

    The first frame after start or reset has no reference and is accepted.

Everything here is a pure function on ``bytes``/``int`` with a 256-entry table: it runs in the 1 kHz
loop for every frame.
"""

from __future__ import annotations

from collections.abc import Sequence
from enum import IntEnum

CRC8_SAE_J1850_POLY = 0x1D
CRC8_SAE_J1850_INIT = 0xFF
CRC8_SAE_J1850_XOR_OUT = 0xFF
ALIVE_COUNTER_MODULO = 16


def _build_crc8_table(poly: int) -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ poly) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table.append(crc)
    return tuple(table)


_CRC8_TABLE: tuple[int, ...] = _build_crc8_table(CRC8_SAE_J1850_POLY)


def crc8_sae_j1850(data: bytes | bytearray | Sequence[int]) -> int:
    """The standard CRC-8/SAE-J1850 of ``data`` (initial value 0xFF, final XOR 0xFF)."""
    table = _CRC8_TABLE
    crc = CRC8_SAE_J1850_INIT
    for byte in data:
        crc = table[crc ^ byte]
    return crc ^ CRC8_SAE_J1850_XOR_OUT


def e2e_crc(payload: bytes | bytearray, crc_byte_index: int, data_id: int) -> int:
    """The E2E CRC of ``payload``: over the data ID (low, high byte), then all but the CRC byte."""
    table = _CRC8_TABLE
    crc = table[CRC8_SAE_J1850_INIT ^ (data_id & 0xFF)]
    crc = table[crc ^ ((data_id >> 8) & 0xFF)]
    for index, byte in enumerate(payload):
        if index != crc_byte_index:
            crc = table[crc ^ byte]
    return crc ^ CRC8_SAE_J1850_XOR_OUT


def protect(payload: bytearray, crc_byte_index: int, data_id: int) -> bytearray:
    """Write the E2E CRC into ``payload[crc_byte_index]`` in place and return ``payload``."""
    payload[crc_byte_index] = e2e_crc(payload, crc_byte_index, data_id)
    return payload


def crc_ok(payload: bytes | bytearray, crc_byte_index: int, data_id: int) -> bool:
    """Whether the CRC byte of ``payload`` matches its data ID and the other bytes."""
    return payload[crc_byte_index] == e2e_crc(payload, crc_byte_index, data_id)


def next_alive_counter(counter: int, modulo: int = ALIVE_COUNTER_MODULO) -> int:
    """The counter a sender puts into its next frame."""
    return (counter + 1) % modulo


class CounterCheck(IntEnum):
    """Verdict of the receiver on one alive counter value."""

    OK = 0
    STALE = 1
    JUMP = 2


def check_alive_counter(
    last_counter: int | None, counter: int, max_jump: int, modulo: int = ALIVE_COUNTER_MODULO
) -> CounterCheck:
    """Judge ``counter`` against the last one received (``None``: nothing received yet)."""
    if last_counter is None:
        return CounterCheck.OK
    delta = (counter - last_counter) % modulo
    if delta == 0:
        return CounterCheck.STALE
    if delta > max_jump:
        return CounterCheck.JUMP
    return CounterCheck.OK
