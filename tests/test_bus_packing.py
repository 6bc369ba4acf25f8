"""hil_plant.bus.packing: the generated Intel pack/unpack give exactly what the reference loops give,
for every message of the DBC and for signed, unsigned and float fields of any width."""

from __future__ import annotations

import random
import struct

import cantools
import pytest

from hil_plant.bus.dbc import load_dbc
from hil_plant.bus.packing import IntelPacker, _pack_fields, _unpack_fields

DB = load_dbc().database

SYNTHETIC = """VERSION ""
BS_:
BU_: A
BO_ 256 Mixed: 8 A
 SG_ S3 : 0|3@1- (1,0) [0|0] "" A
 SG_ U5 : 3|5@1+ (1,0) [0|0] "" A
 SG_ S16 : 8|16@1- (1,0) [0|0] "" A
 SG_ F32 : 24|32@1- (1,0) [0|0] "" A
 SG_ U8 : 56|8@1+ (1,0) [0|0] "" A
BO_ 257 Wide: 8 A
 SG_ D64 : 0|64@1- (1,0) [0|0] "" A
BO_ 258 Empty: 2 A
SIG_VALTYPE_ 256 F32 : 1;
SIG_VALTYPE_ 257 D64 : 2;
"""


def _random_raw(signal: cantools.database.can.Signal, rng: random.Random) -> int | float:
    if signal.is_float:
        value = rng.uniform(-1e6, 1e6)
        return struct.unpack("<f", struct.pack("<f", value))[0] if signal.length == 32 else value
    if signal.is_signed:
        return rng.randrange(-(1 << (signal.length - 1)), 1 << (signal.length - 1))
    return rng.randrange(0, 1 << signal.length)


def _messages() -> list[cantools.database.can.Message]:
    synthetic = cantools.database.load_string(SYNTHETIC, database_format="dbc")
    assert isinstance(synthetic, cantools.database.can.Database)
    return [*DB.messages, *synthetic.messages]


@pytest.mark.parametrize("message", _messages(), ids=lambda m: m.name)
def test_generated_packer_matches_the_reference(message: cantools.database.can.Message) -> None:
    packer = IntelPacker(message)
    rng = random.Random(message.frame_id)
    for _ in range(300):
        raw = [_random_raw(signal, rng) for signal in message.signals]
        payload = packer.pack(raw)
        assert payload == _pack_fields(packer.length, packer._fields, raw)
        assert isinstance(payload, bytearray)
        assert packer.unpack(payload) == _unpack_fields(packer._fields, payload) == raw
        noise = bytes(rng.randrange(256) for _ in range(packer.length))
        # repr: NaN payloads compare equal, and -0.0 stays apart from 0.0.
        assert repr(packer.unpack(noise)) == repr(_unpack_fields(packer._fields, noise))
    # A wrong number of values is a ValueError, as zip(strict=True) made it.
    with pytest.raises(ValueError):
        packer.pack([0] * (len(message.signals) + 1))
