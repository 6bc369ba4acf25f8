"""hil_plant.bus.schedule: each message goes out at its GenMsgCycleTime rate, staggered."""

from __future__ import annotations

from collections import Counter

import pytest

from hil_plant.bus.codec import PlantCodec
from hil_plant.bus.dbc import load_dbc
from hil_plant.bus.plant_maps import default_signal_map
from hil_plant.bus.schedule import TxSchedule


@pytest.mark.parametrize("plant", ["hst", "cylinder", "mts_press"])
def test_plant_schedule_rates_match_the_cycle_times(plant: str) -> None:
    codec = PlantCodec(default_signal_map(plant, load_dbc()))
    cycles = codec.tx_cycle_times_ms()
    schedule = TxSchedule(cycles, loop_rate_hz=1000.0)
    counts = Counter(name for k in range(1000) for name in schedule.due(k))
    for name, cycle_ms in cycles.items():
        assert cycle_ms is not None
        assert counts[name] == round(1000.0 / cycle_ms), name
    assert schedule.frames_per_s() == {name: 1000.0 / c for name, c in cycles.items() if c}


def test_slow_messages_of_one_period_are_staggered() -> None:
    schedule = TxSchedule({"fast": 1.0, "a": 20.0, "b": 20.0, "c": 20.0}, loop_rate_hz=1000.0)
    for k in range(200):
        slow = [name for name in schedule.due(k) if name != "fast"]
        assert len(slow) <= 1
        assert "fast" in schedule.due(k)


def test_non_integer_period_keeps_the_average_rate() -> None:
    schedule = TxSchedule({"odd": 1.5, "event": None}, loop_rate_hz=1000.0)
    due = [schedule.due(k) for k in range(3000)]
    assert sum(len(d) for d in due) == 2000
    assert all(d in ((), ("odd",)) for d in due)


def test_a_cycle_shorter_than_the_loop_goes_every_frame() -> None:
    schedule = TxSchedule({"quick": 0.5}, loop_rate_hz=1000.0)
    assert all(schedule.due(k) == ("quick",) for k in range(10))


def test_loop_rate_must_be_positive() -> None:
    with pytest.raises(ValueError):
        TxSchedule({"a": 1.0}, loop_rate_hz=0.0)
