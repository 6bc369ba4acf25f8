"""hil_plant.bus.e2e: the CRC against an independent implementation, the alive counter rules."""

from __future__ import annotations

import crccheck  # type: ignore[import-untyped]
from hypothesis import given
from hypothesis import strategies as st

from hil_plant.bus.e2e import (
    CounterCheck,
    check_alive_counter,
    crc8_sae_j1850,
    crc_ok,
    e2e_crc,
    next_alive_counter,
    protect,
)


def test_crc8_sae_j1850_check_value() -> None:
    assert crc8_sae_j1850(b"123456789") == 0x4B


@given(st.binary(max_size=64))
def test_crc8_matches_crccheck(data: bytes) -> None:
    assert crc8_sae_j1850(data) == crccheck.crc.Crc8SaeJ1850().calc(data)


@given(st.binary(min_size=8, max_size=8), st.integers(0, 0xFFFF), st.integers(0, 7))
def test_e2e_crc_is_the_crc_of_data_id_then_the_other_bytes(
    payload: bytes, data_id: int, crc_index: int
) -> None:
    expected = crc8_sae_j1850(
        bytes([data_id & 0xFF, data_id >> 8]) + payload[:crc_index] + payload[crc_index + 1 :]
    )
    assert e2e_crc(payload, crc_index, data_id) == expected


@given(st.binary(min_size=8, max_size=8), st.integers(0, 0xFFFF), st.integers(0, 63))
def test_protect_then_check_and_every_single_bit_flip_is_caught(
    payload: bytes, data_id: int, bit: int
) -> None:
    frame = protect(bytearray(payload), 0, data_id)
    assert crc_ok(frame, 0, data_id)
    corrupted = bytearray(frame)
    corrupted[bit // 8] ^= 1 << (bit % 8)
    assert not crc_ok(corrupted, 0, data_id)


@given(st.binary(min_size=8, max_size=8), st.integers(0, 0xFFFF), st.integers(0, 0xFFFF))
def test_another_data_id_fails_unless_it_hashes_alike(payload: bytes, data_id: int, other_id: int) -> None:
    frame = protect(bytearray(payload), 0, data_id)
    if other_id != data_id and e2e_crc(frame, 0, other_id) != e2e_crc(frame, 0, data_id):
        assert not crc_ok(frame, 0, other_id)


def test_alive_counter_rules() -> None:
    assert check_alive_counter(None, 7, max_jump=1) is CounterCheck.OK
    assert check_alive_counter(7, 8, max_jump=1) is CounterCheck.OK
    assert check_alive_counter(15, 0, max_jump=1) is CounterCheck.OK  # wraps modulo 16
    assert check_alive_counter(7, 7, max_jump=2) is CounterCheck.STALE
    assert check_alive_counter(7, 9, max_jump=2) is CounterCheck.OK  # one frame lost
    assert check_alive_counter(7, 10, max_jump=2) is CounterCheck.JUMP
    assert check_alive_counter(7, 6, max_jump=2) is CounterCheck.JUMP  # backwards = 15 ahead
    assert check_alive_counter(255, 0, max_jump=1, modulo=256) is CounterCheck.OK
    assert next_alive_counter(15) == 0
    assert next_alive_counter(255, modulo=256) == 0


@given(st.integers(0, 15), st.integers(1, 15))
def test_a_sender_that_counts_by_one_is_always_accepted(start: int, max_jump: int) -> None:
    last = start
    for _ in range(40):
        counter = next_alive_counter(last)
        assert check_alive_counter(last, counter, max_jump) is CounterCheck.OK
        last = counter
