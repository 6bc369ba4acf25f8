"""Tests of the fixed-rate scheduler, all on the simulated clock (nothing sleeps, nothing is timed).

The frame's work is modelled by advancing the simulated clock, the operating system's wake-up
latency by the clock's ``wake_delay_ns`` hook.
"""

from __future__ import annotations

import itertools
import tracemalloc

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hil_plant.runtime.clock import SimulatedClock
from hil_plant.runtime.scheduler import FixedRateScheduler, Frame, FrameSnapshot

PERIOD_NS = 1_000_000  # 1 kHz


def run_frames(scheduler: FixedRateScheduler, work_ns: list[int]) -> list[FrameSnapshot]:
    """Run one frame per entry of ``work_ns``, each advancing the simulated clock that much."""
    clock = scheduler.clock
    assert isinstance(clock, SimulatedClock)
    frames = []
    for compute_ns in work_ns:
        frame = scheduler.wait()
        frames.append(frame.snapshot())
        clock.advance_ns(compute_ns)
        scheduler.frame_done()
    return frames


def test_period_must_be_positive() -> None:
    with pytest.raises(ValueError):
        FixedRateScheduler(0, SimulatedClock())
    with pytest.raises(ValueError):
        FixedRateScheduler.from_rate_hz(-1.0, SimulatedClock())
    assert FixedRateScheduler.from_rate_hz(2000.0, SimulatedClock()).period_ns == 500_000


def test_first_frame_is_due_at_the_start() -> None:
    clock = SimulatedClock(start_ns=7_000)
    scheduler = FixedRateScheduler(PERIOD_NS, clock)
    frame = scheduler.wait()
    assert (frame.index, frame.deadline_ns, frame.lateness_ns) == (0, 7_000, 0)
    assert scheduler.start_ns == 7_000


def test_explicit_start_in_the_future() -> None:
    clock = SimulatedClock()
    scheduler = FixedRateScheduler(PERIOD_NS, clock)
    scheduler.start(5 * PERIOD_NS)
    frame = scheduler.wait()
    assert frame.deadline_ns == 5 * PERIOD_NS
    assert clock.now_ns() == 5 * PERIOD_NS
    with pytest.raises(RuntimeError):
        scheduler.start()


def test_deadlines_are_absolute_no_drift_over_100k_frames() -> None:
    # Jittery wake-ups (0..199 us) and jittery work (0..499 us) must not move the grid at all.
    n_frames = 100_000
    clock = SimulatedClock(wake_delay_ns=lambda deadline_ns: (deadline_ns // PERIOD_NS * 7919) % 200_000)
    scheduler = FixedRateScheduler(PERIOD_NS, clock)
    start_ns = None
    for k in range(n_frames):
        frame = scheduler.wait()
        if start_ns is None:
            start_ns = frame.deadline_ns
        assert frame.index == k
        assert frame.deadline_ns == start_ns + k * PERIOD_NS
        clock.advance_ns((k * 104_729) % 500_000)
        scheduler.frame_done()
    assert scheduler.frame.deadline_ns == (n_frames - 1) * PERIOD_NS
    assert scheduler.stats.frames == n_frames
    assert scheduler.stats.overruns == 0
    assert scheduler.stats.skipped_frames == 0
    assert clock.sleep_count == n_frames


def test_lateness_is_wake_time_minus_deadline() -> None:
    clock = SimulatedClock(wake_delay_ns=lambda deadline_ns: 37_000)
    scheduler = FixedRateScheduler(PERIOD_NS, clock)
    frames = run_frames(scheduler, [100_000] * 50)
    assert all(frame.lateness_ns == 37_000 for frame in frames)
    assert all(frame.woke_ns == frame.deadline_ns + 37_000 for frame in frames)
    lateness = scheduler.stats.lateness
    assert lateness.count == 50
    assert lateness.percentile_us(50.0) == 37.0
    assert lateness.max_ns == 37_000
    # Compute time runs from the wake-up, so the late wake-up is not counted as work.
    assert scheduler.stats.compute.max_ns == 100_000


def test_late_wake_past_the_next_deadline_is_recorded_then_realigned() -> None:
    # The wake-up for frame 5 (due 5 ms) comes 1.5 ms late: a stall of the process while sleeping.
    clock = SimulatedClock(wake_delay_ns=lambda deadline_ns: 1_500_000 if deadline_ns == 5 * PERIOD_NS else 0)
    scheduler = FixedRateScheduler(PERIOD_NS, clock)
    frames = run_frames(scheduler, [0] * 8)
    assert frames[5].lateness_ns == 1_500_000
    assert scheduler.stats.lateness.max_ns == 1_500_000
    # The frame ended at 6.5 ms, past the 6 ms deadline: an overrun; 6 ms is skipped, 7 ms is next.
    assert frames[6].index == 7
    assert frames[6].deadline_ns == 7 * PERIOD_NS
    assert frames[6].skipped_frames == 1
    assert frames[6].lateness_ns == 0
    assert scheduler.stats.overruns == 1
    assert scheduler.stats.skipped_frames == 1


def test_work_ending_exactly_on_the_next_deadline_is_not_an_overrun() -> None:
    scheduler = FixedRateScheduler(PERIOD_NS, SimulatedClock())
    frames = run_frames(scheduler, [PERIOD_NS] * 5)
    assert [frame.index for frame in frames] == [0, 1, 2, 3, 4]
    assert scheduler.stats.overruns == 0
    assert scheduler.stats.lateness.max_ns == 0


def test_work_one_ns_past_the_next_deadline_skips_it() -> None:
    scheduler = FixedRateScheduler(PERIOD_NS, SimulatedClock())
    frames = run_frames(scheduler, [PERIOD_NS + 1, 0, 0])
    assert [frame.index for frame in frames] == [0, 2, 3]
    assert [frame.skipped_frames for frame in frames] == [0, 1, 0]
    assert scheduler.stats.overruns == 1


def test_overrun_realigns_without_a_burst_of_catch_up_frames() -> None:
    # Frame 3 stalls for 4.5 periods: deadlines 4..7 pass while it runs.
    work_ns = [200_000] * 3 + [4_500_000] + [200_000] * 10
    clock = SimulatedClock()
    scheduler = FixedRateScheduler(PERIOD_NS, clock)
    frames = run_frames(scheduler, work_ns)
    after = frames[4]
    assert after.skipped_frames == 4
    assert after.index == 8
    assert after.deadline_ns == 8 * PERIOD_NS
    assert after.lateness_ns == 0
    # No burst: consecutive frames always start at least one period apart and on the grid.
    for previous, current in itertools.pairwise(frames):
        assert current.woke_ns - previous.woke_ns >= PERIOD_NS
        assert current.deadline_ns % PERIOD_NS == 0
    assert scheduler.stats.overruns == 1
    assert scheduler.stats.skipped_frames == 4
    assert scheduler.stats.frames == len(work_ns)
    assert scheduler.stats.compute.max_ns == 4_500_000


def test_frames_plus_skipped_cover_every_deadline() -> None:
    # What the plant loop relies on to keep plant time equal to wall time.
    work_ns = [300_000, 2_100_000, 0, 999_999, 1_000_001, 7_300_000, 10, 500_000]
    scheduler = FixedRateScheduler(PERIOD_NS, SimulatedClock())
    frames = run_frames(scheduler, work_ns)
    covered = sum(1 + frame.skipped_frames for frame in frames)
    assert covered == frames[-1].index + 1
    stats = scheduler.stats
    assert stats.frames + stats.skipped_frames == frames[-1].index + 1


@settings(max_examples=200, deadline=None)
@given(
    work_ns=st.lists(st.integers(min_value=0, max_value=5 * PERIOD_NS), min_size=1, max_size=60),
    wake_delays_ns=st.lists(st.integers(min_value=0, max_value=3 * PERIOD_NS), min_size=1, max_size=60),
)
def test_scheduler_invariants_under_any_work_and_wake_jitter(
    work_ns: list[int], wake_delays_ns: list[int]
) -> None:
    wake_count = [0]

    def wake_delay_ns(deadline_ns: int) -> int:
        wake_count[0] += 1
        return wake_delays_ns[wake_count[0] % len(wake_delays_ns)]

    clock = SimulatedClock(start_ns=123, wake_delay_ns=wake_delay_ns)
    scheduler = FixedRateScheduler(PERIOD_NS, clock)
    previous_end_ns = None
    previous_index = -1
    overruns = 0
    for compute_ns in work_ns:
        frame = scheduler.wait()
        # On the grid, never before the deadline, index advancing by 1 + skipped.
        assert frame.deadline_ns == 123 + frame.index * PERIOD_NS
        assert frame.woke_ns >= frame.deadline_ns
        assert frame.index == previous_index + 1 + frame.skipped_frames
        if previous_end_ns is not None:
            # The frame run is the first deadline at or after the end of the previous one: no
            # frame starts on a deadline already missed, and no deadline is skipped needlessly.
            assert frame.deadline_ns >= previous_end_ns
            if frame.skipped_frames:
                overruns += 1
                assert frame.deadline_ns - PERIOD_NS < previous_end_ns
        previous_index = frame.index
        clock.advance_ns(compute_ns)
        scheduler.frame_done()
        previous_end_ns = clock.now_ns()
    assert scheduler.stats.overruns == overruns
    assert scheduler.stats.frames == len(work_ns)
    assert scheduler.stats.frames + scheduler.stats.skipped_frames == previous_index + 1


def test_wait_without_frame_done_still_records_compute_time() -> None:
    clock = SimulatedClock()
    scheduler = FixedRateScheduler(PERIOD_NS, clock)
    scheduler.wait()
    clock.advance_ns(250_000)
    scheduler.wait()
    assert scheduler.stats.compute.count == 1
    assert scheduler.stats.compute.max_ns == 250_000


def test_frame_done_without_a_frame_is_an_error() -> None:
    scheduler = FixedRateScheduler(PERIOD_NS, SimulatedClock())
    with pytest.raises(RuntimeError):
        scheduler.frame_done()
    scheduler.wait()
    assert scheduler.frame_done() == 0
    with pytest.raises(RuntimeError):
        scheduler.frame_done()


def test_frame_record_is_reused_and_snapshots_are_not() -> None:
    scheduler = FixedRateScheduler(PERIOD_NS, SimulatedClock())
    first = scheduler.wait()
    snapshot = first.snapshot()
    second = scheduler.wait()
    assert first is second
    assert isinstance(first, Frame)
    assert snapshot.index == 0
    assert second.index == 1


def test_run_stops_after_n_frames() -> None:
    clock = SimulatedClock()
    scheduler = FixedRateScheduler(PERIOD_NS, clock)
    seen: list[int] = []
    stats = scheduler.run(lambda frame: seen.append(frame.index), n_frames=25)
    assert seen == list(range(25))
    assert stats.frames == 25
    assert stats.compute.count == 25


def test_run_stops_on_a_stop_flag_set_by_a_handler() -> None:
    # request_stop() is what a SIGINT/SIGTERM handler calls; here the frame itself stands in for it.
    scheduler = FixedRateScheduler(PERIOD_NS, SimulatedClock())

    def frame_fn(frame: Frame) -> None:
        if frame.index == 9:
            scheduler.request_stop()

    stats = scheduler.run(frame_fn)
    assert stats.frames == 10
    assert scheduler.stop_requested


def test_run_stops_when_should_stop_says_so() -> None:
    clock = SimulatedClock()
    scheduler = FixedRateScheduler(PERIOD_NS, clock)
    stats = scheduler.run(lambda frame: None, should_stop=lambda: clock.now_ns() >= 30 * PERIOD_NS)
    assert stats.frames == 31  # frames 0..30; the check after frame 30 sees 30 ms
    assert scheduler.frame.index == 30


def test_run_keeps_stats_when_the_frame_raises() -> None:
    scheduler = FixedRateScheduler(PERIOD_NS, SimulatedClock())

    def frame_fn(frame: Frame) -> None:
        if frame.index == 3:
            raise KeyError("boom")

    with pytest.raises(KeyError):
        scheduler.run(frame_fn)
    assert scheduler.stats.frames == 4


def test_scheduler_memory_does_not_grow_with_frame_count() -> None:
    clock = SimulatedClock(wake_delay_ns=lambda deadline_ns: deadline_ns % 90_000)
    scheduler = FixedRateScheduler(PERIOD_NS, clock)
    for _ in range(1_000):
        scheduler.wait()
        clock.advance_ns(50_000)
        scheduler.frame_done()
    tracemalloc.start()
    try:
        before_bytes, _ = tracemalloc.get_traced_memory()
        for k in range(100_000):
            scheduler.wait()
            clock.advance_ns(50_000 + k % 300_000)
            scheduler.frame_done()
        after_bytes, _ = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert after_bytes - before_bytes < 4_096
