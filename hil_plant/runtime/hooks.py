"""Hook points of the plant loop, for fault injection and instrumentation.

``PlantLoop`` calls one ``FrameHooks`` object at fixed points of every frame, in this order::

    on_rx_frames(t_s, frames) -> frames          the frames drained from the bus, before decoding
    on_bench_fault(t_s, fault_id, on, value)     for each accepted FaultTrigger frame, while decoding
    on_commands(t_s, commands) -> commands       after decoding and RX supervision, before the step
    on_params(t_s) -> params | None              a parameter set to apply from this frame on
    on_readings(t_s, readings) -> readings       after the step, before encoding
    on_tx_frames(t_s, frames) -> frames          the encoded frames, before they are sent

plus ``on_start`` once before the first frame, ``on_reset`` when the test bench resets the plant,
``active_fault_bits()`` every frame for ``PlantStatus.ActiveFaults`` and ``events()`` once for the
run's summary. ``t_s`` is the frame's time on the loop grid, ``frame_index * period``: plant time
and wall time since the start agree on it.

``commands`` maps every input of the plant model (canonical names) to the value the step will use;
``readings`` maps every reading the plant sends, including the status signals (``plant_state``,
``rx_timeout``, ``overrun_count``, ``active_faults``). Both are fresh dicts each frame: a hook may
change and return them. ``on_params`` returns ``None`` to keep the current set; a returned set is
applied when it is a different object from the last one applied, so a hook can return the same
object every frame for free.

Every method has a no-op default here, so a hook layer overrides only what it needs. A hook that
raises is counted in the loop summary and the frame goes on as if the hook were absent: fault
injection must never stop the plant. A reading a hook makes non-finite is treated like a
non-finite plant state (the loop enters Fault); a sensor fault should send a finite value, out of
range if need be (the codec clamps it and counts the saturation).

A fault script loader (``hil_plant.faults.load_fault_script(path, config) -> FrameHooks``) is what
``hil-plant run --faults F`` looks for.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import can

if TYPE_CHECKING:
    from hil_plant.config import PlantConfig
    from hil_plant.models.base import ModelParams

__all__ = ["FrameHooks"]


class FrameHooks:
    """No-op hooks; subclass and override what a layer needs (module docstring)."""

    def on_start(self, config: PlantConfig, rate_hz: float) -> None:
        """Once, before the first frame: the plant config and the loop rate."""

    def on_reset(self, t_s: float) -> None:
        """The test bench reset the plant (PlantControl Reset): state, inputs and params are back
        to the config's."""

    def on_rx_frames(self, t_s: float, frames: list[can.Message]) -> list[can.Message]:
        return frames

    def on_bench_fault(self, t_s: float, fault_id: int, on: bool, value: float) -> None:
        """A FaultTrigger frame from the test bench: switch fault ``fault_id`` on or off."""

    def on_commands(self, t_s: float, commands: dict[str, float]) -> dict[str, float]:
        return commands

    def on_params(self, t_s: float) -> ModelParams | None:
        return None

    def on_readings(self, t_s: float, readings: dict[str, float]) -> dict[str, float]:
        return readings

    def on_tx_frames(self, t_s: float, frames: list[can.Message]) -> list[can.Message]:
        return frames

    def active_fault_bits(self) -> int:
        """Bit n set while fault id n is active (``PlantStatus.ActiveFaults``, 24 bits)."""
        return 0

    def events(self) -> list[dict[str, Any]]:
        """What the layer did, JSON-ready, for the run's summary."""
        return []
