"""The plant's state machine (``PlantStatus.State``) and the test bench's commands (``PlantControl``).

States: Init until the first valid command, Running, Safe while a command is overdue (the RX
supervision, ``hil_plant.runtime.supervision``) or while the bus is lost, Paused (model frozen,
readings still sent) after a bench Pause until Run, Fault after a non-finite state until a bench
Reset. Precedence: Fault > Paused > Safe > Running > Init.

PlantControl acts on a change of its Command only (the bench repeats it cyclically): run, pause,
reset. A reset puts the plant back to the config's initial state (``on_reset``: the frame
pipeline's model, then the hooks) and clears Fault and pause.

Every change of state is an entry of ``state_changes`` (plant time, state, reason), shared with the
bus link's loss events (``record``); the first 1000 are kept, the rest only counted.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from hil_plant.bus.plant_maps import (
    BENCH_COMMAND_PAUSE,
    BENCH_COMMAND_RESET,
    BENCH_COMMAND_RUN,
    PLANT_STATE_FAULT,
    PLANT_STATE_INIT,
    PLANT_STATE_PAUSED,
    PLANT_STATE_RUNNING,
    PLANT_STATE_SAFE,
)
from hil_plant.runtime.supervision import RxTimeoutSupervisor

__all__ = ["MAX_STATE_CHANGES", "STATE_NAMES", "PlantStateMachine"]

STATE_NAMES: dict[int, str] = {
    PLANT_STATE_INIT: "Init",
    PLANT_STATE_RUNNING: "Running",
    PLANT_STATE_PAUSED: "Paused",
    PLANT_STATE_SAFE: "Safe",
    PLANT_STATE_FAULT: "Fault",
}

MAX_STATE_CHANGES = 1000  # kept for the summary; later ones are only counted


class PlantStateMachine:
    """The state the plant reports, and what moves it (module docstring).

    Parameters
    ----------
    supervisor : RxTimeoutSupervisor
        The RX-timeout supervision of the controller's commands; a bench reset restarts it.
    on_reset : callable ``(frame_index, t_s) -> None``
        Called at a bench reset, after the state is back to Init: puts the model back to its
        initial state and tells the hooks.
    """

    def __init__(self, supervisor: RxTimeoutSupervisor, on_reset: Callable[[int, float], None]) -> None:
        self.supervisor = supervisor
        self._on_reset = on_reset
        self.state = PLANT_STATE_INIT
        self.command_seen = False
        self.paused = False
        # Whether the bus is lost (the bus link says so, see bus_changed): Safe meanwhile.
        self.bus_down = False
        self.fault_reason: str | None = None
        self._last_bench_command: int | None = None
        self.safe_entries = 0
        self.fault_entries = 0
        self.resets = 0
        self.bench_commands = 0
        self.bench_faults = 0
        self.state_changes: list[dict[str, Any]] = []
        self.state_changes_total = 0

    @property
    def state_name(self) -> str:
        return STATE_NAMES.get(self.state, str(self.state))

    def _set_state(self, state: int, t_s: float, reason: str | None = None) -> None:
        if state == self.state:
            return
        self.state = state
        if state == PLANT_STATE_SAFE:
            self.safe_entries += 1
        self.state_changes_total += 1
        if len(self.state_changes) < MAX_STATE_CHANGES:
            change: dict[str, Any] = {"t_s": round(t_s, 9), "state": STATE_NAMES[state]}
            if reason is not None:
                change["reason"] = reason
            self.state_changes.append(change)

    def update_state(self, timed_out: bool, t_s: float) -> None:
        """The state of this frame, from the RX supervision (``timed_out``), the bus and the bench."""
        if self.state == PLANT_STATE_FAULT:
            return
        if self.paused:
            self._set_state(PLANT_STATE_PAUSED, t_s)
        elif self.bus_down:
            self._set_state(PLANT_STATE_SAFE, t_s, "bus lost")
        elif timed_out:
            self._set_state(PLANT_STATE_SAFE, t_s, "rx timeout")
        elif self.command_seen:
            self._set_state(PLANT_STATE_RUNNING, t_s)
        else:
            self._set_state(PLANT_STATE_INIT, t_s)

    def bus_changed(self, down: bool, t_s: float) -> None:
        """The bus was lost (``down``) or is back: the state follows at once."""
        self.bus_down = down
        self.update_state(self.supervisor.timed_out, t_s)

    def enter_fault(self, t_s: float, reason: str) -> None:
        """Fault (``reason`` says why) until a bench reset."""
        if self.state == PLANT_STATE_FAULT:
            return
        self.fault_entries += 1
        self.fault_reason = f"t = {t_s:.6f} s: {reason}"
        self._set_state(PLANT_STATE_FAULT, t_s, reason)

    def record(self, entry: dict[str, Any]) -> None:
        """An event of another part (a bus loss) among the state changes."""
        self.state_changes_total += 1
        if len(self.state_changes) < MAX_STATE_CHANGES:
            self.state_changes.append(entry)

    def bench_control(self, command: int, index: int, t_s: float) -> None:
        """PlantControl: act on a change of Command only (the bench repeats it cyclically)."""
        if command == self._last_bench_command:
            return
        self._last_bench_command = command
        self.bench_commands += 1
        if command == BENCH_COMMAND_PAUSE:
            self.paused = True
        elif command == BENCH_COMMAND_RUN:
            self.paused = False
        elif command == BENCH_COMMAND_RESET:
            self._reset(index, t_s)

    def _reset(self, index: int, t_s: float) -> None:
        """Back to Init with Fault and pause cleared; the model follows (``on_reset``)."""
        self.resets += 1
        self.supervisor.reset(index)
        self.command_seen = False
        self.paused = False
        self.fault_reason = None
        self.state = PLANT_STATE_INIT
        self.state_changes_total += 1
        if len(self.state_changes) < MAX_STATE_CHANGES:
            self.state_changes.append({"t_s": round(t_s, 9), "state": "Init", "reason": "bench reset"})
        self._on_reset(index, t_s)

    def supervision_summary(self) -> dict[str, Any]:
        """The summary's ``supervision``: the RX timeouts and the Safe entries."""
        supervisor = self.supervisor
        return {
            "timeout_frames": dict(supervisor.limits_frames),
            "rx_timeouts": supervisor.timeouts,
            "recoveries": supervisor.recoveries,
            "rx_timeout_now": supervisor.timed_out,
            "safe_entries": self.safe_entries,
        }

    def bench_summary(self) -> dict[str, Any]:
        """The summary's ``bench``: the test bench's commands and fault triggers."""
        return {
            "commands": self.bench_commands,
            "resets": self.resets,
            "fault_triggers": self.bench_faults,
        }
