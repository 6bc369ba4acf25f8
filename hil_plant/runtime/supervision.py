"""RX-timeout supervision of the controller's command messages.

A command message of cycle time ``T_cmd`` is overdue when no *valid* frame of it (accepted by the
codec: length, CRC, alive counter and range all good) has arrived for ``rx_timeout_cycles``
command cycles. In loop frames of period ``T_loop`` that is ``ceil(cycles * T_cmd / T_loop)``
frames. A frame that arrives and is rejected counts as nothing: a controller that sends garbage is
as absent as one that sends nothing.

The supervisor works on frame indices of the loop grid, not on arrival timestamps, so it behaves
the same on the wall clock and in simulated time. Counting starts at the loop's start (or at a
reset) as if a command had arrived then: a controller gets the same grace period to come up as it
gets between two commands.

While any supervised message is overdue the supervisor reports a timeout; the loop then drives the
supervised inputs to their safe values and says Safe with the RxTimeout flag. The first valid frame
ends the timeout (recovery): the E2E counter check already rejects one frame after a long gap (a
counter jump re-synchronises), so a recovery needs a sender that is really back.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

__all__ = ["RxTimeoutSupervisor", "timeout_frames"]


def timeout_frames(rx_timeout_cycles: int, cycle_time_ms: float, loop_rate_hz: float) -> int:
    """Loop frames without a valid frame after which a message of ``cycle_time_ms`` is overdue."""
    if rx_timeout_cycles < 1:
        raise ValueError(f"rx_timeout_cycles must be >= 1, got {rx_timeout_cycles}")
    # The tolerance keeps 3 cycles of 1 ms at 1 kHz at 3 frames despite binary rounding.
    return max(1, math.ceil(rx_timeout_cycles * cycle_time_ms * loop_rate_hz / 1000.0 - 1e-9))


class RxTimeoutSupervisor:
    """Tracks the last valid frame of each supervised message, in loop frame indices."""

    __slots__ = ("_last_valid", "limits_frames", "recoveries", "timed_out", "timeouts")

    def __init__(self, limits_frames: Mapping[str, int], start_index: int = 0) -> None:
        # message name -> frames without a valid frame after which it is overdue
        self.limits_frames: dict[str, int] = dict(limits_frames)
        self._last_valid: dict[str, int] = dict.fromkeys(self.limits_frames, start_index)
        self.timed_out = False
        # Entries into the timed-out condition and exits from it, since the start.
        self.timeouts = 0
        self.recoveries = 0

    @classmethod
    def for_messages(
        cls,
        cycle_times_ms: Mapping[str, float | None],
        rx_timeout_cycles: int,
        loop_rate_hz: float,
    ) -> RxTimeoutSupervisor:
        """A supervisor of every cyclic message in ``cycle_times_ms`` (event messages are not)."""
        limits = {
            name: timeout_frames(rx_timeout_cycles, cycle_ms, loop_rate_hz)
            for name, cycle_ms in cycle_times_ms.items()
            if cycle_ms
        }
        return cls(limits)

    def supervises(self, message_name: str) -> bool:
        return message_name in self._last_valid

    def valid(self, message_name: str, frame_index: int) -> None:
        """A valid frame of ``message_name`` arrived in loop frame ``frame_index``."""
        if message_name in self._last_valid:
            self._last_valid[message_name] = frame_index

    def check(self, frame_index: int) -> bool:
        """Whether a supervised message is overdue in frame ``frame_index``; counts transitions."""
        overdue = False
        for name, last in self._last_valid.items():
            if frame_index - last >= self.limits_frames[name]:
                overdue = True
                break
        if overdue and not self.timed_out:
            self.timeouts += 1
        elif self.timed_out and not overdue:
            self.recoveries += 1
        self.timed_out = overdue
        return overdue

    def reset(self, frame_index: int) -> None:
        """Start counting afresh from ``frame_index`` (plant reset by the test bench)."""
        for name in self._last_valid:
            self._last_valid[name] = frame_index
        self.timed_out = False

    def frames_since_valid(self, frame_index: int) -> dict[str, int]:
        return {name: frame_index - last for name, last in self._last_valid.items()}
