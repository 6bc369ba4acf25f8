"""The fixed-rate scheduler: absolute deadlines, lateness, compute time, overruns, re-alignment.

Frame ``k`` of a scheduler started at ``start_ns`` is due at ``start_ns + k * period_ns``. The
scheduler keeps that grid (``due += period``, as python-can's cyclic sender does), so wake-up errors
never add up to drift: after 100 k frames the deadlines are exactly where the first one said.

Per frame::

    frame = scheduler.wait()     # sleep to the deadline; lateness = woke - deadline
    ...the frame's work...       # plant time of this frame: frame.index * period_ns
    scheduler.frame_done()       # compute time = now - woke

Overruns. When the loop comes back to ``wait()`` after the next deadline has already passed (long
work, or a wake-up so late that the frame could not finish in time), that is an overrun. The
scheduler then re-aligns to the clock: it skips every deadline that has passed, counts them, and
sleeps to the first deadline still ahead. It never runs a burst of catch-up frames, and every frame
still starts on the grid. ``frame.skipped_frames`` says how many deadlines were passed over just
before this frame, and ``frame.index`` jumps by ``1 + skipped_frames``, so a plant loop that
integrates ``(1 + frame.skipped_frames) * period_ns`` per frame (or sets plant time to
``frame.index * period_ns``) keeps plant time equal to wall time since the start.

Stopping. ``request_stop()`` only sets a flag, so it is safe to call from a SIGINT/SIGTERM handler;
``run()`` checks it before every frame. Python runs the handler between bytecodes in the main thread
and resumes an interrupted ``time.sleep`` (PEP 475), so the loop stops within one or two periods.

Allocation: the :class:`Frame` record is one object reused for every frame (copy it with
``snapshot()`` to keep it); the statistics are fixed-size tables (see ``stats``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from hil_plant.runtime.clock import Clock
from hil_plant.runtime.stats import SchedulerStats

__all__ = ["FixedRateScheduler", "Frame", "FrameSnapshot"]


@dataclass(frozen=True, slots=True)
class FrameSnapshot:
    """An immutable copy of a :class:`Frame`, for a caller that keeps frame records."""

    index: int
    deadline_ns: int
    woke_ns: int
    lateness_ns: int
    skipped_frames: int


class Frame:
    """The frame being run. One instance per scheduler, overwritten by every ``wait()``.

    - ``index``: the deadline's slot on the grid since the start (``deadline_ns = start_ns +
      index * period_ns``); it jumps by ``1 + skipped_frames`` after an overrun.
    - ``deadline_ns``: when the frame was due, on the clock's time base.
    - ``woke_ns``: when the scheduler actually woke for it.
    - ``lateness_ns``: ``woke_ns - deadline_ns``.
    - ``skipped_frames``: deadlines passed over just before this frame (0 unless it follows an
      overrun).
    """

    __slots__ = ("deadline_ns", "index", "lateness_ns", "skipped_frames", "woke_ns")

    def __init__(self) -> None:
        self.index = -1
        self.deadline_ns = 0
        self.woke_ns = 0
        self.lateness_ns = 0
        self.skipped_frames = 0

    def snapshot(self) -> FrameSnapshot:
        return FrameSnapshot(
            self.index, self.deadline_ns, self.woke_ns, self.lateness_ns, self.skipped_frames
        )

    def __repr__(self) -> str:
        return (
            f"Frame(index={self.index}, deadline_ns={self.deadline_ns}, woke_ns={self.woke_ns}, "
            f"lateness_ns={self.lateness_ns}, skipped_frames={self.skipped_frames})"
        )


class FixedRateScheduler:
    """Run frames on a fixed grid of absolute deadlines of ``period_ns`` on ``clock``."""

    __slots__ = (
        "_clock",
        "_frame",
        "_frame_open",
        "_start_ns",
        "_stop_requested",
        "period_ns",
        "stats",
    )

    def __init__(self, period_ns: int, clock: Clock) -> None:
        if period_ns <= 0:
            raise ValueError(f"period_ns must be > 0, got {period_ns}")
        self.period_ns = period_ns
        self._clock = clock
        self.stats = SchedulerStats(period_ns)
        self._frame = Frame()
        self._start_ns: int | None = None
        # True between wait() and frame_done(): the compute time of the frame is still to record.
        self._frame_open = False
        self._stop_requested = False

    @classmethod
    def from_rate_hz(cls, rate_hz: float, clock: Clock) -> FixedRateScheduler:
        if rate_hz <= 0:
            raise ValueError(f"rate_hz must be > 0, got {rate_hz}")
        return cls(round(1e9 / rate_hz), clock)

    @property
    def clock(self) -> Clock:
        return self._clock

    @property
    def start_ns(self) -> int | None:
        """Deadline of frame 0; None until the scheduler has started."""
        return self._start_ns

    @property
    def frame(self) -> Frame:
        """The current frame record (the one ``wait()`` returned last)."""
        return self._frame

    def start(self, start_ns: int | None = None) -> None:
        """Anchor the grid: frame 0 is due at ``start_ns`` (default: now).

        ``wait()`` starts the scheduler itself if this was not called; call it to put the first
        deadline in the future (e.g. to let the bus settle) or to share a start with another clock
        user.
        """
        if self._start_ns is not None:
            raise RuntimeError("the scheduler has already started")
        self._start_ns = self._clock.now_ns() if start_ns is None else start_ns

    def wait(self) -> Frame:
        """End the previous frame, sleep to the next deadline and return the frame to run.

        If ``frame_done()`` was not called for the previous frame, its compute time runs to now.
        """
        clock = self._clock
        frame = self._frame
        period_ns = self.period_ns
        stats = self.stats
        now_ns = clock.now_ns()
        if self._start_ns is None:
            self._start_ns = now_ns
        if frame.index < 0:
            # Frame 0: due at the start, whatever the time is now (start() may lie in the future).
            index = 0
            deadline_ns = self._start_ns
            skipped = 0
        else:
            if self._frame_open:
                stats.compute.record_ns(now_ns - frame.woke_ns)
            index = frame.index + 1
            deadline_ns = frame.deadline_ns + period_ns
            skipped = 0
            if now_ns > deadline_ns:
                # Overrun: re-align to the first deadline not yet passed (a deadline equal to now is
                # still on time) and skip the rest; never a burst of catch-up frames.
                stats.overruns += 1
                skipped = (now_ns - deadline_ns + period_ns - 1) // period_ns
                index += skipped
                deadline_ns += skipped * period_ns
                stats.skipped_frames += skipped
        clock.sleep_until_ns(deadline_ns)
        woke_ns = clock.now_ns()
        lateness_ns = woke_ns - deadline_ns
        stats.lateness.record_ns(lateness_ns)
        stats.frames += 1
        frame.index = index
        frame.deadline_ns = deadline_ns
        frame.woke_ns = woke_ns
        frame.lateness_ns = lateness_ns
        frame.skipped_frames = skipped
        self._frame_open = True
        return frame

    def frame_done(self) -> int:
        """Mark the end of the frame's work; record and return its compute time in ns."""
        if not self._frame_open:
            raise RuntimeError("frame_done() without a frame: call wait() first")
        compute_ns = self._clock.now_ns() - self._frame.woke_ns
        self.stats.compute.record_ns(compute_ns)
        self._frame_open = False
        return compute_ns

    def request_stop(self) -> None:
        """Ask ``run()`` to stop before its next frame. Safe from a signal handler: sets a flag."""
        self._stop_requested = True

    @property
    def stop_requested(self) -> bool:
        return self._stop_requested

    def run(
        self,
        frame_fn: Callable[[Frame], object],
        n_frames: int | None = None,
        should_stop: Callable[[], bool] | None = None,
    ) -> SchedulerStats:
        """Run ``frame_fn(frame)`` once per frame until ``n_frames`` frames have run,
        ``should_stop()`` returns true, or ``request_stop()`` was called; return the statistics.

        ``n_frames`` counts frames that ran (skipped deadlines do not count). ``should_stop`` is
        checked before each frame, e.g. ``threading.Event().is_set``. An exception from ``frame_fn``
        ends the run and propagates; the statistics up to it are kept.
        """
        frames_run = 0
        while not self._stop_requested:
            if n_frames is not None and frames_run >= n_frames:
                break
            if should_stop is not None and should_stop():
                break
            frame = self.wait()
            frame_fn(frame)
            self.frame_done()
            frames_run += 1
        return self.stats

    def __repr__(self) -> str:
        return (
            f"FixedRateScheduler(period_ns={self.period_ns}, clock={self._clock!r}, "
            f"frames={self.stats.frames}, overruns={self.stats.overruns})"
        )
