"""The parts of the plant loop on their own: the state machine without a loop or a bus, and the
constructors' documentation of every parameter (numpydoc ``Parameters``, as scipy writes it)."""

from __future__ import annotations

import inspect
import re

import pytest

from hil_plant.bus.plant_maps import (
    BENCH_COMMAND_PAUSE,
    BENCH_COMMAND_RESET,
    BENCH_COMMAND_RUN,
    PLANT_STATE_FAULT,
    PLANT_STATE_INIT,
    PLANT_STATE_PAUSED,
    PLANT_STATE_RUNNING,
)
from hil_plant.runtime.link import BusLink
from hil_plant.runtime.loop import PlantLoop
from hil_plant.runtime.pipeline import FramePipeline
from hil_plant.runtime.plant_state import PlantStateMachine
from hil_plant.runtime.supervision import RxTimeoutSupervisor


def _machine() -> tuple[PlantStateMachine, list[tuple[int, float, int]]]:
    """A state machine and the (frame, time, state) of each on_reset call."""
    resets: list[tuple[int, float, int]] = []
    machines: list[PlantStateMachine] = []
    machine = PlantStateMachine(
        RxTimeoutSupervisor({"HstValveCmd": 3}),
        on_reset=lambda index, t_s: resets.append((index, t_s, machines[0].state)),
    )
    machines.append(machine)
    return machine, resets


def test_state_precedence_fault_paused_safe_running_init() -> None:
    machine, _ = _machine()
    machine.update_state(False, 0.0)
    assert machine.state == PLANT_STATE_INIT and machine.state_changes == []
    machine.command_seen = True
    machine.update_state(False, 0.001)
    assert machine.state == PLANT_STATE_RUNNING
    machine.bus_changed(True, 0.002)
    assert machine.state_changes[-1] == {"t_s": 0.002, "state": "Safe", "reason": "bus lost"}
    machine.update_state(True, 0.003)  # timed out as well: still the one Safe
    assert len(machine.state_changes) == 2
    machine.bus_changed(False, 0.004)  # the supervisor is not timed out: Running again
    assert machine.state == PLANT_STATE_RUNNING
    machine.update_state(True, 0.005)
    assert machine.state_changes[-1] == {"t_s": 0.005, "state": "Safe", "reason": "rx timeout"}
    machine.bench_control(BENCH_COMMAND_PAUSE, 6, 0.006)
    machine.update_state(True, 0.006)
    assert machine.state == PLANT_STATE_PAUSED
    machine.enter_fault(0.007, "test")
    machine.bench_control(BENCH_COMMAND_RUN, 8, 0.008)
    machine.update_state(False, 0.008)
    assert machine.state == PLANT_STATE_FAULT and machine.fault_reason == "t = 0.007000 s: test"
    assert machine.safe_entries == 2 and machine.fault_entries == 1
    assert machine.state_changes_total == len(machine.state_changes) == 6


def test_bench_acts_on_a_change_of_command_and_reset_returns_to_init() -> None:
    machine, resets = _machine()
    machine.enter_fault(0.1, "non-finite")
    for _ in range(3):  # the bench repeats its command cyclically: one reset
        machine.bench_control(BENCH_COMMAND_RESET, 100, 0.1)
    assert machine.bench_commands == 1 and machine.resets == 1
    assert resets == [(100, 0.1, PLANT_STATE_INIT)]
    assert machine.fault_reason is None and not machine.paused and not machine.command_seen
    assert machine.state_changes[-1] == {"t_s": 0.1, "state": "Init", "reason": "bench reset"}
    assert machine.bench_summary() == {"commands": 1, "resets": 1, "fault_triggers": 0}


def _documented_parameters(cls: type) -> list[str]:
    doc = inspect.getdoc(cls) or ""
    section = doc.split("Parameters\n----------\n", 1)
    assert len(section) == 2, f"{cls.__name__} has no Parameters section"
    body = re.split(r"\n\n[A-Z][a-z]+\n-+\n", section[1], maxsplit=1)[0]
    return re.findall(r"^(\w+) :", body, flags=re.MULTILINE)


@pytest.mark.parametrize("cls", [PlantLoop, FramePipeline, BusLink, PlantStateMachine])
def test_the_constructor_documents_every_parameter_in_order(cls: type) -> None:
    parameters = list(inspect.signature(cls).parameters)
    assert _documented_parameters(cls) == parameters
