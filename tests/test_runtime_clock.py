"""Tests of the clocks: the simulated clock's lockstep semantics and the wall clock's contract.

No test sleeps or measures wall time; the wall clock is checked only for what holds on any machine.
"""

from __future__ import annotations

import pytest

from hil_plant.runtime.clock import Clock, SimulatedClock, WallClock


def test_both_clocks_satisfy_the_protocol() -> None:
    assert isinstance(SimulatedClock(), Clock)
    assert isinstance(WallClock(), Clock)


def test_simulated_sleep_jumps_to_the_deadline_and_never_back() -> None:
    clock = SimulatedClock(start_ns=1_000)
    clock.sleep_until_ns(5_000)
    assert clock.now_ns() == 5_000
    # A deadline already passed returns at once and leaves time where it is.
    clock.sleep_until_ns(2_000)
    assert clock.now_ns() == 5_000
    assert clock.sleep_count == 2


def test_simulated_advance_models_compute_time() -> None:
    clock = SimulatedClock()
    clock.advance_ns(250_000)
    clock.advance_ns(0)
    assert clock.now_ns() == 250_000
    with pytest.raises(ValueError, match="cannot go back"):
        clock.advance_ns(-1)


def test_simulated_wake_delay_is_added_after_the_deadline() -> None:
    clock = SimulatedClock(wake_delay_ns=lambda deadline_ns: deadline_ns // 100)
    clock.sleep_until_ns(1_000_000)
    assert clock.now_ns() == 1_010_000


def test_simulated_wake_delay_cannot_be_early() -> None:
    clock = SimulatedClock(wake_delay_ns=lambda deadline_ns: -1)
    with pytest.raises(ValueError, match="never early"):
        clock.sleep_until_ns(10)


def test_wall_clock_past_deadline_returns_without_sleeping() -> None:
    clock = WallClock()
    before_ns = clock.now_ns()
    clock.sleep_until_ns(before_ns - 1_000_000_000)
    assert clock.now_ns() >= before_ns


def test_wall_clock_rejects_negative_spin() -> None:
    with pytest.raises(ValueError):
        WallClock(spin_ns=-1)
