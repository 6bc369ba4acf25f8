"""Clocks for the real-time loop: the wall clock and a lockstep simulated clock.

Everything in ``hil_plant.runtime`` that needs time takes a :class:`Clock`, so the same scheduler
runs against the operating system's monotonic clock on a HIL bench and against a deterministic
simulated clock in tests and batch runs (the injectable ``time_fn`` habit of simple-pid).

A clock has two operations, both in integer nanoseconds on one monotonic time base:

- ``now_ns()``: the current time; never goes backwards.
- ``sleep_until_ns(deadline_ns)``: return no earlier than ``deadline_ns`` (at once if it has
  passed).

Deadlines are absolute: the caller keeps ``due_ns += period_ns`` and the clock sleeps only what is
left, so errors in one wake-up never accumulate into drift.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Protocol, runtime_checkable

__all__ = ["Clock", "SimulatedClock", "WallClock"]


@runtime_checkable
class Clock(Protocol):
    """A monotonic time source that can sleep to an absolute deadline."""

    def now_ns(self) -> int:
        """Current monotonic time in nanoseconds."""
        ...

    def sleep_until_ns(self, deadline_ns: int) -> None:
        """Return no earlier than ``deadline_ns`` on the ``now_ns()`` time base."""
        ...


class WallClock:
    """The operating system's monotonic clock (``time.perf_counter_ns``).

    ``sleep_until_ns`` hands the time left to ``time.sleep``; on Linux CPython >= 3.11 turns that
    into ``clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)``, the same clock ``perf_counter_ns``
    reads, so the wake-up error is the kernel's timer latency and timer slack, not Python's
    arithmetic.

    ``spin_ns`` > 0 sleeps only until ``deadline_ns - spin_ns`` and busy-waits the rest. That
    trades a CPU for lower wake-up jitter; worth it only on an isolated core, so it is off by
    default.
    """

    __slots__ = ("spin_ns",)

    def __init__(self, spin_ns: int = 0) -> None:
        if spin_ns < 0:
            raise ValueError(f"spin_ns must be >= 0, got {spin_ns}")
        self.spin_ns = spin_ns

    def now_ns(self) -> int:
        return time.perf_counter_ns()

    def sleep_until_ns(self, deadline_ns: int) -> None:
        sleep_until_ns = deadline_ns - self.spin_ns
        # A loop, not one call: a platform whose sleep may return early (a signal on an old
        # CPython, a coarse timer elsewhere) still never wakes the caller before its deadline.
        while (remaining_ns := sleep_until_ns - time.perf_counter_ns()) > 0:
            time.sleep(remaining_ns * 1e-9)
        if self.spin_ns:
            while time.perf_counter_ns() < deadline_ns:
                pass

    def __repr__(self) -> str:
        return f"WallClock(spin_ns={self.spin_ns})"


class SimulatedClock:
    """A lockstep clock for tests and faster-than-real-time runs: it never really sleeps.

    ``sleep_until_ns`` jumps simulated time to the deadline (or leaves it if the deadline has
    passed); ``advance_ns`` moves it forward by a given amount, which stands for the compute time
    of a frame or a stall of the process. ``wake_delay_ns``, if given, is called with each deadline
    slept to and returns how many nanoseconds late the wake-up is (>= 0): a deterministic model of
    the operating system's wake-up latency, so lateness statistics can be tested without a real
    timer.
    """

    __slots__ = ("_now_ns", "sleep_count", "wake_delay_ns")

    def __init__(self, start_ns: int = 0, wake_delay_ns: Callable[[int], int] | None = None) -> None:
        self._now_ns = start_ns
        self.wake_delay_ns = wake_delay_ns
        # How often sleep_until_ns was called: lets a test check that a loop slept once per frame.
        self.sleep_count = 0

    def now_ns(self) -> int:
        return self._now_ns

    def sleep_until_ns(self, deadline_ns: int) -> None:
        self.sleep_count += 1
        if deadline_ns > self._now_ns:
            self._now_ns = deadline_ns
        if self.wake_delay_ns is not None:
            delay_ns = self.wake_delay_ns(deadline_ns)
            if delay_ns < 0:
                raise ValueError(f"wake_delay_ns returned {delay_ns} ns; a wake-up is never early")
            self._now_ns += delay_ns

    def advance_ns(self, duration_ns: int) -> None:
        """Move simulated time forward by ``duration_ns`` (compute time, a stall)."""
        if duration_ns < 0:
            raise ValueError(f"a monotonic clock cannot go back: advance_ns({duration_ns})")
        self._now_ns += duration_ns

    def __repr__(self) -> str:
        return f"SimulatedClock(now_ns={self._now_ns})"
