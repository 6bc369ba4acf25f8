"""Tests of the empty-loop baseline benchmark, on the simulated clock only.

The benchmark's figures come from running it; these tests check its plumbing and arithmetic.
"""

from __future__ import annotations

import json

import pytest

from hil_plant.bench.empty_loop import empty_loop_lateness, main
from hil_plant.runtime.clock import SimulatedClock


def test_empty_loop_runs_one_frame_per_deadline_of_the_duration() -> None:
    stats = empty_loop_lateness(2000.0, 0.5, SimulatedClock())
    assert stats.frames == 1000
    assert stats.period_ns == 500_000
    assert stats.overruns == 0
    assert stats.lateness.max_ns == 0


def test_empty_loop_reports_wake_latency_and_stalls() -> None:
    clock = SimulatedClock(
        wake_delay_ns=lambda deadline_ns: 2_500_000 if deadline_ns == 100_000_000 else 20_000
    )
    stats = empty_loop_lateness(1000.0, 1.0, clock)
    # The stall at 100 ms costs two deadlines (101, 102 ms); the run still ends at 1 s.
    assert stats.frames == 998
    assert stats.skipped_frames == 2
    assert stats.overruns == 1
    assert stats.lateness.percentile_us(50.0) == pytest.approx(20.0, rel=0.005)
    assert stats.lateness.max_ns == 2_500_000


def test_empty_loop_rejects_a_non_positive_duration() -> None:
    with pytest.raises(ValueError):
        empty_loop_lateness(1000.0, 0.0, SimulatedClock())


def test_bench_main_prints_json_on_the_last_line(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    # Keep the command's plumbing under test without timing anything: a simulated clock stands in.
    import hil_plant.bench.empty_loop as bench

    monkeypatch.setattr(bench, "WallClock", SimulatedClock)
    assert main(["--rate-hz", "1000", "--duration-s", "0.05"]) == 0
    last_line = capsys.readouterr().out.strip().splitlines()[-1]
    result = json.loads(last_line)
    assert result["stats"]["frames"] == 50
    assert result["rate_hz"] == 1000.0
