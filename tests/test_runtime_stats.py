"""Tests of the streaming duration histogram and the scheduler statistics.

Percentiles are compared with the exact nearest-rank percentile of the same samples (the histogram
promises 0.4 %; the tests allow 1 %) and, for large samples of known distributions, with the
distribution's own quantiles (a few percent, the sampling error included).
"""

from __future__ import annotations

import json
import math
import tracemalloc
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hil_plant.runtime.stats import DurationHistogram, SchedulerStats


def exact_nearest_rank_ns(samples_ns: list[int], percent: float) -> int:
    ordered = sorted(samples_ns)
    rank = max(1, math.ceil(round(percent / 100.0 * len(ordered), 6)))
    return ordered[rank - 1]


def histogram_of(samples_ns: list[int] | np.ndarray) -> DurationHistogram:
    histogram = DurationHistogram()
    for value_ns in samples_ns:
        histogram.record_ns(int(value_ns))
    return histogram


def test_empty_histogram_reads_zero() -> None:
    histogram = DurationHistogram()
    assert histogram.count == 0
    assert histogram.percentile_ns(99.0) == 0.0
    assert histogram.mean_ns == 0.0
    assert histogram.as_dict()["count"] == 0


def test_constant_series_reads_back_exactly() -> None:
    histogram = histogram_of([123_456_789] * 1000)
    for percent in (0.0, 50.0, 99.0, 99.9, 100.0):
        assert histogram.percentile_ns(percent) == 123_456_789
    assert histogram.mean_ns == 123_456_789


def test_small_values_are_exact() -> None:
    samples_ns = list(range(256))
    histogram = histogram_of(samples_ns)
    assert histogram.percentile_ns(50.0) == exact_nearest_rank_ns(samples_ns, 50.0)
    assert histogram.min_ns == 0
    assert histogram.max_ns == 255


def test_p99_9_of_a_thousand_samples_is_the_largest_but_one() -> None:
    # 99.9 % of 1000 is rank 999 exactly; floating point must not push it to rank 1000.
    samples_ns = [1_000 * k for k in range(1, 1001)]
    histogram = histogram_of(samples_ns)
    assert histogram.percentile_ns(99.9) == pytest.approx(999_000, rel=0.005)
    assert histogram.percentile_ns(100.0) == 1_000_000


def test_negative_values_are_counted_not_lost() -> None:
    histogram = histogram_of([-5, 10, 20])
    assert histogram.min_ns == -5
    assert histogram.negative_count == 1
    assert histogram.count == 3
    assert histogram.as_dict()["negative_count"] == 1


def test_values_beyond_the_table_keep_an_exact_max() -> None:
    huge_ns = 1 << 45
    histogram = histogram_of([1_000, huge_ns])
    assert histogram.max_ns == huge_ns
    assert histogram.percentile_ns(100.0) == huge_ns


def test_percent_outside_0_100_is_rejected() -> None:
    with pytest.raises(ValueError):
        DurationHistogram().percentile_ns(101.0)


@settings(max_examples=200, deadline=None)
@given(
    samples_ns=st.lists(st.integers(min_value=0, max_value=10**11), min_size=1, max_size=400),
    percent=st.sampled_from([0.0, 1.0, 50.0, 90.0, 99.0, 99.9, 100.0]),
)
def test_percentile_within_half_a_percent_of_exact(samples_ns: list[int], percent: float) -> None:
    histogram = histogram_of(samples_ns)
    exact_ns = exact_nearest_rank_ns(samples_ns, percent)
    assert histogram.percentile_ns(percent) == pytest.approx(exact_ns, rel=0.005, abs=1.0)
    assert histogram.count == len(samples_ns)
    assert histogram.mean_ns == pytest.approx(sum(samples_ns) / len(samples_ns))
    assert histogram.min_ns == min(samples_ns)
    assert histogram.max_ns == max(samples_ns)


@pytest.mark.parametrize(
    ("name", "draw", "quantile"),
    [
        # Exponential wake-up latency, mean 50 us: quantile(q) = -mean * ln(1 - q).
        (
            "exponential",
            lambda rng, n: rng.exponential(50_000.0, n),
            lambda q: -50_000.0 * math.log(1.0 - q),
        ),
        # Uniform compute time 100..300 us.
        (
            "uniform",
            lambda rng, n: rng.uniform(100_000.0, 300_000.0, n),
            lambda q: 100_000.0 + q * 200_000.0,
        ),
    ],
)
def test_percentiles_of_known_distributions(
    name: str,
    draw: Callable[[np.random.Generator, int], np.ndarray],
    quantile: Callable[[float], float],
) -> None:
    rng = np.random.default_rng(20060101)
    samples_ns = np.round(draw(rng, 400_000)).astype(np.int64)
    histogram = histogram_of(samples_ns)
    for percent in (50.0, 99.0, 99.9):
        expected_ns = quantile(percent / 100.0)
        assert histogram.percentile_ns(percent) == pytest.approx(expected_ns, rel=0.03), name


def test_memory_does_not_grow_with_sample_count() -> None:
    histogram = DurationHistogram()
    rng = np.random.default_rng(7)
    samples_ns = [int(v) for v in rng.integers(0, 20_000_000, 200_000)]
    for value_ns in samples_ns[:1_000]:
        histogram.record_ns(value_ns)
    tracemalloc.start()
    try:
        before_bytes, _ = tracemalloc.get_traced_memory()
        for value_ns in samples_ns:
            histogram.record_ns(value_ns)
        after_bytes, _ = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    # A few hundred bytes of interpreter noise at most; growing per sample would be ~MB here.
    assert after_bytes - before_bytes < 4_096
    assert DurationHistogram.memory_bytes() < 64 * 1024


def test_reset_forgets_everything() -> None:
    histogram = histogram_of([5, 5_000, 5_000_000])
    histogram.reset()
    assert histogram.count == 0
    assert histogram.percentile_ns(50.0) == 0.0
    histogram.record_ns(42)
    assert histogram.percentile_ns(50.0) == 42


def test_scheduler_stats_as_dict_is_json_in_microseconds() -> None:
    stats = SchedulerStats(period_ns=500_000)
    stats.lateness.record_ns(30_000)
    stats.compute.record_ns(120_000)
    stats.frames = 1
    summary = json.loads(json.dumps(stats.as_dict()))
    assert summary["period_us"] == 500.0
    assert summary["frames"] == 1
    assert summary["overruns"] == 0
    assert summary["skipped_frames"] == 0
    assert summary["lateness_us"]["p50_us"] == 30.0
    assert summary["compute_us"]["max_us"] == 120.0
    assert set(summary["lateness_us"]) >= {
        "count",
        "mean_us",
        "min_us",
        "p50_us",
        "p99_us",
        "p99_9_us",
        "max_us",
    }
    assert "\n" not in stats.summary()
    assert "2000 Hz" in stats.summary()


def test_a_window_since_a_snapshot_holds_only_the_later_durations() -> None:
    histogram = DurationHistogram()
    for value_ns in (1_000, 2_000, 3_000, 500_000):
        histogram.record_ns(value_ns)
    snapshot = histogram.copy()
    for value_ns in (10_000, 20_000, 30_000):
        histogram.record_ns(value_ns)
    window = histogram.since(snapshot)
    assert window.count == 3
    assert window.total_ns == 60_000
    # the window's figures come from its own bins: the earlier 500 us outlier is not in it
    assert 9_000 <= window.min_ns <= 10_000
    assert 30_000 <= window.max_ns <= 31_000
    assert window.percentile_ns(50.0) == pytest.approx(20_000, rel=0.02)
    # the snapshot did not move with the histogram it was taken of
    assert snapshot.count == 4 and snapshot.max_ns == 500_000
    assert histogram.since(histogram.copy()).count == 0
