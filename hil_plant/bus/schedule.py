"""Which messages are due at each frame of a fixed-rate loop, from their ``GenMsgCycleTime``.

A message of cycle ``T`` ms in a loop of ``f`` Hz has a period of ``p = T * f / 1000`` frames
(at least 1: the loop sends no faster than it runs). Its n-th transmission is due at
``offset + n * p`` frames and goes out in the first frame at or after that instant, so the average
rate is exactly ``1000 / T`` frames/s even when ``p`` is not an integer, and there is no drift:
the rule depends only on the frame index, not on any state.

Messages with the same period are staggered (offsets 0, 1, 2, ... frames) so that the slow frames
of one loop cycle do not all queue at once behind the fast ones. Event messages (no cycle time) are
never due; their sender transmits them when the event happens.
"""

from __future__ import annotations

import math
from collections.abc import Mapping


class TxSchedule:
    """The due messages per loop frame; ``due(k)`` is a table lookup when periods are integers."""

    #: Largest hyperperiod (in frames) worth a precomputed table.
    MAX_TABLE_FRAMES = 100_000

    def __init__(self, cycle_times_ms: Mapping[str, float | None], loop_rate_hz: float) -> None:
        if not loop_rate_hz > 0:
            raise ValueError(f"loop rate must be positive, not {loop_rate_hz}")
        self.loop_rate_hz = float(loop_rate_hz)
        periods: dict[str, float] = {}
        for name, cycle_ms in cycle_times_ms.items():
            if cycle_ms:
                periods[name] = max(1.0, float(cycle_ms) * self.loop_rate_hz / 1000.0)
        self.periods_frames: dict[str, float] = periods
        offsets: dict[str, float] = {}
        seen_per_period: dict[float, int] = {}
        for name, period in periods.items():
            rank = seen_per_period.get(period, 0)
            seen_per_period[period] = rank + 1
            offsets[name] = float(rank % max(1, math.floor(period)))
        self.offsets_frames: dict[str, float] = offsets
        self._table: tuple[tuple[str, ...], ...] | None = None
        if all(p.is_integer() for p in periods.values()):
            hyperperiod = math.lcm(*(int(p) for p in periods.values())) if periods else 1
            if hyperperiod <= self.MAX_TABLE_FRAMES:
                self._table = tuple(self._due_by_rule(k) for k in range(hyperperiod))

    def _due_by_rule(self, frame_index: int) -> tuple[str, ...]:
        due = []
        for name, period in self.periods_frames.items():
            shifted = frame_index - self.offsets_frames[name]
            # Due in frame k when a transmission instant lies in (k - 1, k].
            if math.floor(shifted / period) != math.floor((shifted - 1) / period):
                due.append(name)
        return tuple(due)

    def due(self, frame_index: int) -> tuple[str, ...]:
        """Names of the messages to send in loop frame ``frame_index`` (0, 1, 2, ...)."""
        table = self._table
        if table is not None:
            return table[frame_index % len(table)]
        return self._due_by_rule(frame_index)

    def frames_per_s(self) -> dict[str, float]:
        """Average rate of each cyclic message under this schedule."""
        return {name: self.loop_rate_hz / period for name, period in self.periods_frames.items()}
