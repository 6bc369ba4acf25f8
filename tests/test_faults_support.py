"""Helpers of the fault tests: scripts built inline, the loop's hook order driven by hand, and a
probe that records what each hook received and returned in a real plant loop run.

It holds no tests itself; the ``test_faults_*`` modules import it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from functools import cache
from typing import Any

import can

from hil_plant.bus.dbc import load_dbc
from hil_plant.config import PlantConfig, load_config, resolve_config
from hil_plant.faults import FaultInjector, parse_fault_script
from hil_plant.models.base import FloatArray, ModelParams
from hil_plant.runtime.hooks import FrameHooks
from hil_plant.runtime.rig import VirtualRig
from hil_plant.runtime.settings import LoopSettings
from hil_plant.solver.simulate import steady_state

FRAME_S = 1.0e-3


def decode_signals(frame_id: int, data: bytes | bytearray) -> dict[str, Any]:
    """The physical signal values of one frame of the project's DBC, by DBC signal name."""
    decoded = load_dbc().database.decode_message(frame_id, bytes(data))
    assert isinstance(decoded, dict)
    return decoded


def plant_config(name: str = "hst") -> PlantConfig:
    """The shipped config of ``name``, one object per plant for the whole session."""
    return _config(name)


@cache
def _config(name: str) -> PlantConfig:
    # Cached by the name alone (a cache on plant_config would key plant_config() and
    # plant_config("hst") apart, and parameter sets are compared by identity).
    return load_config(resolve_config(name))


def initial_state(name: str = "hst") -> FloatArray:
    return _initial_state(name)


@cache
def _initial_state(name: str) -> FloatArray:
    config = plant_config(name)
    return steady_state(config.model, config.params, config.model.input_vector(config.initial_inputs))


def injector(*entries: dict[str, Any], plant: str = "hst", seed: int = 0) -> FaultInjector:
    """A fault script of ``entries`` for the shipped config of ``plant``."""
    return parse_fault_script({"seed": seed, "faults": list(entries)}, plant_config(plant), "test.yaml")


# ---------------------------------------------------------------------------------- by hand


@dataclass
class HandFrame:
    """What one hand-driven frame gave back."""

    t_s: float
    readings: dict[str, float]
    commands: dict[str, float]
    params: ModelParams | None
    rx: list[can.Message]
    tx: list[can.Message]
    bits: int


def drive(
    hooks: FaultInjector,
    frames: int,
    readings: Callable[[int], dict[str, float]] | None = None,
    commands: Callable[[int], dict[str, float]] | None = None,
    rx: Callable[[int], list[can.Message]] | None = None,
    tx: Callable[[int], list[can.Message]] | None = None,
    bench: dict[int, tuple[int, bool, float]] | None = None,
    plant: str = "hst",
) -> list[HandFrame]:
    """Call the hooks in the loop's order for ``frames`` frames (no model, no bus).

    ``readings(k)`` and friends give the values of frame k (defaults: constants); ``bench`` maps a
    frame index to a FaultTrigger (fault_id, on, value) decoded in that frame. The loop runs the
    script's config (``plant``'s, with the effects the script attaches).
    """
    config = hooks.config
    assert config.rig.name == plant
    model = config.model
    hooks.on_start(config, 1.0 / FRAME_S)
    out: list[HandFrame] = []
    for k in range(frames):
        t_s = k * FRAME_S
        rx_frames = hooks.on_rx_frames(t_s, rx(k) if rx else [])
        if bench and k in bench:
            hooks.on_bench_fault(t_s, *bench[k])
        given_commands = (
            commands(k) if commands else dict(zip(model.input_names, model.input_defaults, strict=True))
        )
        applied = hooks.on_commands(t_s, dict(given_commands))
        params = hooks.on_params(t_s)
        given = readings(k) if readings else {name: 1.0 + i for i, name in enumerate(model.output_names)}
        given = {**given, "plant_state": 1, "rx_timeout": 0, "overrun_count": 0, "active_faults": 0}
        sent = hooks.on_readings(t_s, dict(given))
        tx_frames = hooks.on_tx_frames(t_s, tx(k) if tx else [])
        out.append(
            HandFrame(
                t_s,
                dict(sent),
                dict(applied),
                params,
                list(rx_frames),
                list(tx_frames),
                hooks.active_fault_bits(),
            )
        )
    return out


def active_frames(result: Sequence[HandFrame], bit: int = 0) -> list[int]:
    """Frame indices in which ``bit`` was set."""
    return [k for k, frame in enumerate(result) if frame.bits >> bit & 1]


# ---------------------------------------------------------------------------------- in the loop


@dataclass
class LoopFrame:
    """What the probe saw in one loop frame."""

    t_s: float
    rx_in: list[can.Message] = field(default_factory=list)
    rx_out: list[can.Message] = field(default_factory=list)
    commands_in: dict[str, float] = field(default_factory=dict)
    commands_out: dict[str, float] = field(default_factory=dict)
    params: ModelParams | None = None
    readings_in: dict[str, float] = field(default_factory=dict)
    readings_out: dict[str, float] = field(default_factory=dict)
    tx_in: list[can.Message] = field(default_factory=list)
    tx_out: list[can.Message] = field(default_factory=list)
    bits: int = 0


class Probe(FrameHooks):
    """Wraps the hooks under test and keeps, per frame, their input and output."""

    def __init__(self, inner: FrameHooks | None = None) -> None:
        self.inner = inner if inner is not None else FrameHooks()
        self.frames: list[LoopFrame] = []
        self.bench_calls: list[tuple[float, int, bool, float]] = []

    def _frame(self, t_s: float) -> LoopFrame:
        if not self.frames or self.frames[-1].t_s != t_s:
            self.frames.append(LoopFrame(t_s))
        return self.frames[-1]

    def on_start(self, config: PlantConfig, rate_hz: float) -> None:
        self.inner.on_start(config, rate_hz)

    def on_reset(self, t_s: float) -> None:
        self.inner.on_reset(t_s)

    def on_rx_frames(self, t_s: float, frames: list[can.Message]) -> list[can.Message]:
        record = self._frame(t_s)
        record.rx_in = list(frames)
        out = self.inner.on_rx_frames(t_s, frames)
        record.rx_out = list(out)
        return out

    def on_bench_fault(self, t_s: float, fault_id: int, on: bool, value: float) -> None:
        self.bench_calls.append((t_s, fault_id, on, value))
        self.inner.on_bench_fault(t_s, fault_id, on, value)

    def on_commands(self, t_s: float, commands: dict[str, float]) -> dict[str, float]:
        record = self._frame(t_s)
        record.commands_in = dict(commands)
        out = self.inner.on_commands(t_s, commands)
        record.commands_out = dict(out)
        return out

    def on_params(self, t_s: float) -> ModelParams | None:
        record = self._frame(t_s)
        record.params = self.inner.on_params(t_s)
        return record.params

    def on_readings(self, t_s: float, readings: dict[str, float]) -> dict[str, float]:
        record = self._frame(t_s)
        record.readings_in = dict(readings)
        out = self.inner.on_readings(t_s, readings)
        record.readings_out = dict(out)
        record.bits = self.inner.active_fault_bits()
        return out

    def on_tx_frames(self, t_s: float, frames: list[can.Message]) -> list[can.Message]:
        record = self._frame(t_s)
        record.tx_in = list(frames)
        out = self.inner.on_tx_frames(t_s, frames)
        record.tx_out = list(out)
        return out

    def active_fault_bits(self) -> int:
        return self.inner.active_fault_bits()

    def events(self) -> list[dict[str, Any]]:
        return self.inner.events()


@dataclass
class LoopRun:
    probe: Probe
    summary: dict[str, Any]
    captured: list[can.Message]
    rig: VirtualRig

    @property
    def frames(self) -> list[LoopFrame]:
        return self.probe.frames

    def events(self, event: str | None = None) -> list[dict[str, Any]]:
        found: list[dict[str, Any]] = self.summary["fault_events"]
        return [e for e in found if event is None or e["event"] == event]

    def column(self, where: str, name: str) -> list[float]:
        """A value per frame: ``where`` is readings_in, readings_out, commands_in or commands_out."""
        return [float(getattr(frame, where)[name]) for frame in self.frames]


Bench = Iterable[tuple[float, str, dict[str, float]]]


def run_loop(
    hooks: FrameHooks | None,
    duration_s: float,
    plant: str = "hst",
    controller: bool = True,
    setpoint: float | None = None,
    bench: Bench = (),
    rx_timeout_cycles: int | None = None,
) -> LoopRun:
    """The plant loop in simulated time with ``hooks`` under a probe; the bench sends ``bench``
    (plant time, message, values) and captures every frame it sees on the bus."""
    # a script that switches on an effect of the rig's library runs the rig with it attached
    config = getattr(hooks, "config", None) or plant_config(plant)
    settings = LoopSettings.from_config(config)
    if rx_timeout_cycles is not None or not controller:
        # Without a controller the config's initial valve command must hold: no timeout.
        settings = dataclasses.replace(settings, rx_timeout_cycles=rx_timeout_cycles or 10**6)
    probe = Probe(hooks)
    rig = VirtualRig(
        config,
        controller=controller,
        setpoint=setpoint,
        hooks=probe,
        settings=settings,
        initial_state=initial_state(plant),
        capture=True,
    )
    with rig:
        for at_s, message, values in bench:
            rig.send_bench(message, values, at_s=at_s)
        rig.run(duration_s)
        summary = rig.summary()
    return LoopRun(probe, summary, list(rig.captured), rig)


def frames_of(frames: Iterable[can.Message], frame_id: int) -> list[bytes]:
    return [bytes(frame.data) for frame in frames if frame.arbitration_id == frame_id]
