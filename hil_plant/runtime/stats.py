"""Streaming timing statistics of the real-time loop, in constant memory.

:class:`DurationHistogram` records durations in integer nanoseconds into a fixed table of bins laid
out like an HDR histogram: exact 1 ns bins below 256 ns, then 128 bins per octave up to 2**40 ns
(about 18 minutes). A bin is at most 1/128 of its value wide, so a percentile read from the table is
within 0.4 % of the exact sample percentile (plus half a nanosecond). The table is one
``array('q')`` of 4,352 counters (35 KiB) allocated up front: an hour at 2 kHz (7.2 M frames) or a
week costs the same memory, and recording a value allocates nothing that lives on.

The bin index comes from ``int.bit_length`` and shifts, not ``math.log``: integer work keeps the
per-frame cost to a few hundred nanoseconds of Python.

:class:`SchedulerStats` groups what the fixed-rate scheduler measures per frame:

- lateness: actual wake-up time minus the frame's deadline;
- compute: time from wake-up to the end of the frame's work;
- counts of frames, overruns (a frame ended after the next deadline) and deadlines skipped.

``as_dict()`` gives a JSON-ready summary in microseconds; percentiles follow the nearest-rank rule
(the smallest recorded value with at least ``p`` % of the samples at or below it).
"""

from __future__ import annotations

import math
from array import array
from typing import Any

import numpy as np

__all__ = ["DurationHistogram", "SchedulerStats"]

# Layout of the bins (see the module docstring). 8 sub-bucket bits: values below 2**8 ns get one bin
# each, every octave above gets 2**7 bins.
_SUB_BITS = 8
_SUB_COUNT = 1 << _SUB_BITS  # 256
_HALF_COUNT = _SUB_COUNT >> 1  # 128 bins per octave
_MAX_BIT_LENGTH = 40  # 2**40 ns ~ 18 min: longer values share the last bin (max stays exact)
_BIN_COUNT = _SUB_COUNT + (_MAX_BIT_LENGTH - _SUB_BITS) * _HALF_COUNT  # 4352
_LAST_BIN = _BIN_COUNT - 1

# The percentiles every summary reports, with their JSON key.
_SUMMARY_PERCENTILES: tuple[tuple[str, float], ...] = (
    ("p50_us", 50.0),
    ("p99_us", 99.0),
    ("p99_9_us", 99.9),
)


def _bin_lower_and_width_ns(bin_index: int) -> tuple[int, int]:
    """Smallest value of a bin and its width, both in ns (the inverse of the index formula)."""
    if bin_index < _SUB_COUNT:
        return bin_index, 1
    offset = bin_index - _SUB_COUNT
    shift = offset // _HALF_COUNT + 1
    mantissa = offset % _HALF_COUNT + _HALF_COUNT
    return mantissa << shift, 1 << shift


class DurationHistogram:
    """Count, mean, min, max and percentiles of durations in ns, in fixed memory."""

    __slots__ = ("_counts", "count", "max_ns", "min_ns", "negative_count", "total_ns")

    def __init__(self) -> None:
        self._counts = array("q", bytes(8 * _BIN_COUNT))
        self.count = 0
        self.total_ns = 0
        self.min_ns = 0
        self.max_ns = 0
        # Values below zero (a clock that woke before its deadline) are counted in the 0 ns bin;
        # this says how many there were, because a correct clock never produces one.
        self.negative_count = 0

    def reset(self) -> None:
        """Forget every sample (e.g. after a warm-up), keeping the same table."""
        counts = self._counts
        for bin_index in range(_BIN_COUNT):
            counts[bin_index] = 0
        self.count = 0
        self.total_ns = 0
        self.min_ns = 0
        self.max_ns = 0
        self.negative_count = 0

    def record_ns(self, value_ns: int) -> None:
        """Add one duration. The hot path: integer arithmetic only, no lasting allocation."""
        if self.count == 0:
            self.min_ns = self.max_ns = value_ns
        elif value_ns > self.max_ns:
            self.max_ns = value_ns
        elif value_ns < self.min_ns:
            self.min_ns = value_ns
        self.count += 1
        self.total_ns += value_ns
        if value_ns < _SUB_COUNT:
            if value_ns < 0:
                self.negative_count += 1
                value_ns = 0
            self._counts[value_ns] += 1
            return
        shift = value_ns.bit_length() - _SUB_BITS
        bin_index = _SUB_COUNT + (shift - 1) * _HALF_COUNT + (value_ns >> shift) - _HALF_COUNT
        if bin_index > _LAST_BIN:
            bin_index = _LAST_BIN
        self._counts[bin_index] += 1

    @property
    def mean_ns(self) -> float:
        return self.total_ns / self.count if self.count else 0.0

    def percentile_ns(self, percent: float) -> float:
        """The ``percent`` percentile (0..100) by nearest rank, in ns; 0.0 when empty.

        The value is the midpoint of the bin holding that rank, clamped to [min, max], so p0 and
        p100 are exact and a constant series reads back exactly.
        """
        if not 0.0 <= percent <= 100.0:
            raise ValueError(f"percent must be within 0..100, got {percent}")
        if self.count == 0:
            return 0.0
        # round() first: 99.9 / 100 * 1000 is 999.0000000000001 in binary floating point, and a
        # plain ceil would then pick the rank above the intended one.
        rank = max(1, math.ceil(round(percent / 100.0 * self.count, 6)))
        if rank >= self.count:
            return float(self.max_ns)
        cumulative = np.cumsum(np.frombuffer(self._counts, dtype=np.int64))
        bin_index = int(np.searchsorted(cumulative, rank, side="left"))
        if bin_index == _LAST_BIN:
            # The last bin is open-ended: its midpoint means nothing, the max bounds it from above.
            return float(self.max_ns)
        lower_ns, width_ns = _bin_lower_and_width_ns(bin_index)
        value_ns = lower_ns + (width_ns - 1) / 2.0
        return float(min(max(value_ns, self.min_ns), self.max_ns))

    def percentile_us(self, percent: float) -> float:
        return self.percentile_ns(percent) / 1e3

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready summary in microseconds."""
        summary: dict[str, Any] = {
            "count": self.count,
            "mean_us": round(self.mean_ns / 1e3, 3),
            "min_us": round(self.min_ns / 1e3, 3),
        }
        for key, percent in _SUMMARY_PERCENTILES:
            summary[key] = round(self.percentile_us(percent), 3)
        summary["max_us"] = round(self.max_ns / 1e3, 3)
        if self.negative_count:
            summary["negative_count"] = self.negative_count
        return summary

    def copy(self) -> DurationHistogram:
        """A snapshot of the counts so far (``since`` of a later state gives a window's figures)."""
        snapshot = DurationHistogram()
        snapshot._counts = array("q", self._counts)
        snapshot.count = self.count
        snapshot.total_ns = self.total_ns
        snapshot.min_ns = self.min_ns
        snapshot.max_ns = self.max_ns
        snapshot.negative_count = self.negative_count
        return snapshot

    def since(self, earlier: DurationHistogram) -> DurationHistogram:
        """The durations recorded after the snapshot ``earlier`` of this histogram: a window.

        The window's min and max are its outermost non-empty bins' bounds (the samples themselves
        are not kept), so its percentiles are those of the bins, as everywhere else."""
        window = DurationHistogram()
        counts = np.frombuffer(self._counts, dtype=np.int64) - np.frombuffer(earlier._counts, dtype=np.int64)
        window._counts = array("q", counts.tobytes())
        window.count = self.count - earlier.count
        window.total_ns = self.total_ns - earlier.total_ns
        window.negative_count = self.negative_count - earlier.negative_count
        filled = np.flatnonzero(counts)
        if filled.size:
            low_ns, _ = _bin_lower_and_width_ns(int(filled[0]))
            high_ns, high_width_ns = _bin_lower_and_width_ns(int(filled[-1]))
            window.min_ns = max(low_ns, self.min_ns)
            top_ns = high_ns + high_width_ns - 1
            window.max_ns = self.max_ns if filled[-1] == _LAST_BIN else min(top_ns, self.max_ns)
        return window

    @staticmethod
    def memory_bytes() -> int:
        """Bytes held by the bin table: a constant, whatever the number of samples."""
        return 8 * _BIN_COUNT

    def __repr__(self) -> str:
        return (
            f"DurationHistogram(count={self.count}, p50_us={self.percentile_us(50):.1f}, "
            f"max_us={self.max_ns / 1e3:.1f})"
        )


class SchedulerStats:
    """What the fixed-rate scheduler measured: lateness, compute time, overruns, skipped
    deadlines."""

    __slots__ = ("compute", "frames", "lateness", "overruns", "period_ns", "skipped_frames")

    def __init__(self, period_ns: int) -> None:
        self.period_ns = period_ns
        self.lateness = DurationHistogram()
        self.compute = DurationHistogram()
        # Frames whose work actually ran (skipped deadlines are not frames).
        self.frames = 0
        # Frames that ended after the next deadline (by long work or by a late wake-up).
        self.overruns = 0
        # Deadlines passed over when re-aligning after overruns.
        self.skipped_frames = 0

    def reset(self) -> None:
        self.lateness.reset()
        self.compute.reset()
        self.frames = 0
        self.overruns = 0
        self.skipped_frames = 0

    def as_dict(self) -> dict[str, Any]:
        return {
            "period_us": round(self.period_ns / 1e3, 3),
            "frames": self.frames,
            "overruns": self.overruns,
            "skipped_frames": self.skipped_frames,
            "lateness_us": self.lateness.as_dict(),
            "compute_us": self.compute.as_dict(),
        }

    def summary(self) -> str:
        """One line for a log or the end of a run."""
        lateness = self.lateness
        compute = self.compute
        return (
            f"{self.frames} frames at {1e9 / self.period_ns:g} Hz; lateness p50 "
            f"{lateness.percentile_us(50):.1f} us, p99 {lateness.percentile_us(99):.1f} us, "
            f"max {lateness.max_ns / 1e3:.1f} us; compute p99 {compute.percentile_us(99):.1f} us, "
            f"max {compute.max_ns / 1e3:.1f} us; {self.overruns} overruns, "
            f"{self.skipped_frames} skipped"
        )

    def __repr__(self) -> str:
        return f"SchedulerStats({self.summary()})"
