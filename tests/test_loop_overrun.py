"""Overruns in simulated time: a frame that takes longer than its period (the SimulatedClock is
advanced inside the frame) makes the scheduler skip deadlines, and the loop integrates the skipped
interval so that plant time stays frame_index * period."""

from __future__ import annotations

import dataclasses
from functools import cache

import numpy as np
import pytest

from hil_plant.config import PlantConfig, load_config, resolve_config
from hil_plant.models.base import FloatArray
from hil_plant.runtime.clock import SimulatedClock
from hil_plant.runtime.hooks import FrameHooks
from hil_plant.runtime.rig import VirtualRig
from hil_plant.runtime.settings import LoopSettings
from hil_plant.solver.simulate import Solver, steady_state

PERIOD_NS = 1_000_000


@cache
def hst() -> tuple[PlantConfig, FloatArray]:
    config = load_config(resolve_config("hst"))
    x0 = steady_state(config.model, config.params, config.model.input_vector(config.initial_inputs))
    return config, x0


class Stall(FrameHooks):
    """Holds the frames listed for ``stall_ns`` of simulated time (work that overran)."""

    def __init__(self, clock: SimulatedClock, stalls: dict[int, int]) -> None:
        self.clock = clock
        self.stalls = dict(stalls)
        self.frame_times: list[float] = []

    def on_commands(self, t_s: float, commands: dict[str, float]) -> dict[str, float]:
        self.frame_times.append(t_s)
        stall_ns = self.stalls.pop(round(t_s * 1000), None)
        if stall_ns is not None:
            self.clock.advance_ns(stall_ns)
        return commands


def never_timing_out(config: PlantConfig) -> LoopSettings:
    return dataclasses.replace(LoopSettings.from_config(config), rx_timeout_cycles=10**6)


def reference_state(config: PlantConfig, x0: FloatArray, frames: int) -> FloatArray:
    """The state after ``frames`` frames at the config's constant initial inputs."""
    solver = Solver(config.model, config.params, config.solver.frame_s, config.solver.substeps)
    x = x0.copy()
    u = config.model.input_vector(config.initial_inputs)
    for _ in range(frames):
        assert solver.step(x, u)
    return x


def test_overrun_skips_deadlines_and_plant_time_stays_on_the_grid() -> None:
    config, x0 = hst()
    with VirtualRig(config, controller=False, settings=never_timing_out(config), initial_state=x0) as rig:
        stall = Stall(rig.clock, {10: 3 * PERIOD_NS + PERIOD_NS // 2})
        rig.loop.hooks = stall
        rig.run(0.05)
        summary = rig.summary()
        # Frame 10 ends at 13.5 ms: deadlines 11, 12 and 13 ms are skipped, frame 14 runs next.
        assert [round(t * 1000) for t in stall.frame_times[9:13]] == [9, 10, 14, 15]
        timing = summary["timing"]
        assert timing["overruns"] == 1
        assert timing["skipped_frames"] == 3
        assert timing["catch_up_frames"] == 3
        assert summary["frames"] == 47
        assert summary["plant_time_s"] == pytest.approx(0.05)
        # The model went through every one of the 50 frames: the same state as 50 steps in a row.
        np.testing.assert_array_equal(rig.loop.x, reference_state(config, x0, 50))


def test_overrun_past_the_end_still_integrates_to_the_end() -> None:
    config, x0 = hst()
    with VirtualRig(config, controller=False, settings=never_timing_out(config), initial_state=x0) as rig:
        rig.loop.hooks = Stall(rig.clock, {18: 10 * PERIOD_NS})
        rig.run(0.02)
        assert rig.summary()["plant_time_s"] == pytest.approx(0.02)
        np.testing.assert_array_equal(rig.loop.x, reference_state(config, x0, 20))


def test_messages_due_in_skipped_frames_are_sent_after_the_overrun() -> None:
    config, x0 = hst()
    with VirtualRig(
        config, controller=False, settings=never_timing_out(config), initial_state=x0, capture=True
    ) as rig:
        # PlantStatus is due at frames 0, 20, 40, ... (HstFeedbackSlow and HstFlows at 1, 2 + 20 n).
        rig.loop.hooks = Stall(rig.clock, {19: 3 * PERIOD_NS})
        rig.run(0.03)
        status_frames = [f for f in rig.captured if f.arbitration_id == 0x1A0]
        slow_frames = [f for f in rig.captured if f.arbitration_id == 0x190]
    assert len(status_frames) == 2  # frames 0 and 22 (the one due at 20 went out late)
    assert len(slow_frames) == 2


def test_closed_loop_rides_through_repeated_overruns() -> None:
    config, x0 = hst()
    with VirtualRig(config, initial_state=x0) as rig:
        # Each stall ends a third of a period past the second deadline: two deadlines skipped.
        stalls = {k: 2 * PERIOD_NS + PERIOD_NS // 3 for k in range(50, 1500, 100)}
        rig.loop.hooks = Stall(rig.clock, stalls)
        rig.run(1.5)
        summary = rig.summary()
        assert rig.loop.readings["speed_rad_s"] == pytest.approx(50.0, abs=0.5)
        # PlantStatus.OverrunCount tells the bench.
        assert rig.bench_readings["overrun_count"] == summary["timing"]["overruns"] == len(stalls)
    assert summary["plant_time_s"] == pytest.approx(1.5)
    assert summary["timing"]["catch_up_frames"] == summary["timing"]["skipped_frames"] == 2 * len(stalls)


def test_a_stall_longer_than_the_catch_up_limit_loses_plant_time_and_says_so() -> None:
    config, x0 = hst()
    with VirtualRig(config, controller=False, settings=never_timing_out(config), initial_state=x0) as rig:
        assert rig.loop.max_catch_up_frames == 100  # 0.1 s at 1 kHz
        rig.loop.hooks = Stall(rig.clock, {10: 250 * PERIOD_NS})
        rig.run(0.5)
        summary = rig.summary()
        timing = summary["timing"]
        # Frame 10 ends at 260 ms: 249 deadlines skipped, 100 of them integrated, 149 lost.
        assert timing["skipped_frames"] == 249
        assert timing["catch_up_frames"] == 100
        assert timing["lost_frames"] == 149
        assert summary["frame_time_s"] == pytest.approx(0.5)
        assert summary["plant_time_s"] == pytest.approx(0.5 - 0.149)
        np.testing.assert_array_equal(rig.loop.x, reference_state(config, x0, 500 - 149))
