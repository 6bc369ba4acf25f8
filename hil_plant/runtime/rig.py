"""An in-process HIL rig: plant loop, reference controller and test bench on one virtual bus.

Three python-can ``virtual`` Bus objects on one private channel, stepped in lockstep by a
``SimulatedClock``: no threads, no sleeping, the same frames every run. It is what the loop's own
tests use, and what a fault-injection or acceptance test can use to put a plant and a controller
under test in a known place::

    rig = VirtualRig("hst", setpoint=50.0)
    rig.send_bench("HstLoadSetpoint", {"load_resistance_Nsm5": 6.0e10}, at_s=1.0)
    rig.run(2.0)
    rig.bench_readings["speed_rad_s"]      # what the bench decoded from the plant's frames
    rig.close()

Each plant frame runs the plant (RX, step, TX), then the controller peer (reads the plant's
frames, sends its command: the plant decodes it in the next frame), then the bench peer (sends the
frames scheduled up to now, decodes every frame on the bus). ``controller_enabled = False`` silences
the controller as if its process had died; ``captured`` keeps every frame the bench saw when
``capture=True``.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Mapping, Sequence
from typing import Any

import can

from hil_plant.bus.codec import FrameCodec
from hil_plant.bus.virtual import VirtualBus
from hil_plant.config import PlantConfig, load_config, resolve_config
from hil_plant.controllers import ControlLoopSpec, ReferenceController
from hil_plant.models.base import FloatArray
from hil_plant.runtime.clock import SimulatedClock
from hil_plant.runtime.hooks import FrameHooks
from hil_plant.runtime.loop import Peer, PlantLoop
from hil_plant.runtime.recorder import RunRecorder
from hil_plant.runtime.settings import LoopSettings

__all__ = ["TEST_BENCH_NODE", "VirtualRig"]

TEST_BENCH_NODE = "TestBench"
_channel_numbers = itertools.count()


class VirtualRig:
    """Plant loop + reference controller + test bench on a private virtual channel."""

    def __init__(
        self,
        config: PlantConfig | str,
        *,
        controller: bool = True,
        setpoint: float | None = None,
        controller_spec: ControlLoopSpec | None = None,
        hooks: FrameHooks | None = None,
        settings: LoopSettings | None = None,
        recorder: RunRecorder | None = None,
        initial_state: FloatArray | None = None,
        extra_peers: Sequence[Peer] = (),
        capture: bool = False,
        channel: str | None = None,
    ) -> None:
        if isinstance(config, str):
            config = load_config(resolve_config(config))
        self.config = config
        self.settings = settings if settings is not None else LoopSettings.from_config(config)
        self.channel = channel or f"hil_plant_rig_{os.getpid()}_{next(_channel_numbers)}"
        self.clock = SimulatedClock()
        self._buses: list[can.BusABC] = []
        self.plant_bus = self._open()
        self.bench_bus = self._open()
        self.controller: ReferenceController | None = None
        self.controller_enabled = True
        if controller:
            self.controller = ReferenceController(
                config.rig.name,
                self._open(),
                setpoint=setpoint,
                spec=controller_spec,
                signal_map=self.settings.signal_map,
            )
        signal_map = self.settings.signal_map
        bench_messages = [
            name
            for role in ("commands", "setpoints")
            for name in signal_map.messages(role)
            if TEST_BENCH_NODE in signal_map.dbc.message(name).senders
        ]
        self.bench_codec = FrameCodec(
            signal_map, tx_messages=bench_messages, rx_messages=signal_map.messages("readings")
        )
        self.capture = capture
        self.captured: list[can.Message] = []
        self._scheduled: list[tuple[float, int, can.Message]] = []
        self._order = itertools.count()
        peers: list[Peer] = [self._controller_peer, *extra_peers, self._bench_peer]
        self.loop = PlantLoop(
            config,
            self.plant_bus,
            self.clock,
            settings=self.settings,
            hooks=hooks,
            peers=peers,
            recorder=recorder,
            initial_state=initial_state,
        )

    def _open(self) -> can.BusABC:
        # receive_own_messages stays off: each node sees the others' frames, as on a real bus.
        bus = VirtualBus(channel=self.channel)
        self._buses.append(bus)
        return bus

    # ------------------------------------------------------------------------------ peers

    def _controller_peer(self, t_s: float) -> None:
        controller = self.controller
        if controller is None:
            return
        if self.controller_enabled:
            controller.step(t_s)
        else:
            # A dead controller reads nothing either; drop what queues up for it.
            while controller.bus.recv(timeout=0.0) is not None:
                pass

    def _bench_peer(self, t_s: float) -> None:
        scheduled = self._scheduled
        while scheduled and scheduled[0][0] <= t_s + 1e-12:
            self.bench_bus.send(scheduled.pop(0)[2])
        codec = self.bench_codec
        while (frame := self.bench_bus.recv(timeout=0.0)) is not None:
            if self.capture:
                self.captured.append(frame)
            codec.decode(frame)

    # ------------------------------------------------------------------------------ bench

    def send_frame(self, frame: can.Message, at_s: float | None = None) -> None:
        """Put ``frame`` on the bus from the bench at plant time ``at_s`` (default: the next
        frame); the plant decodes it in the frame after."""
        when = self.loop.time_s if at_s is None else at_s
        self._scheduled.append((when, next(self._order), frame))
        self._scheduled.sort(key=lambda entry: (entry[0], entry[1]))

    def bench_frame(self, message_name: str, values: Mapping[str, float]) -> can.Message:
        """A test-bench frame of ``message_name`` with its next alive counter and CRC."""
        return self.bench_codec.encode_message(message_name, values)

    def send_bench(self, message_name: str, values: Mapping[str, float], at_s: float | None = None) -> None:
        """Encode now (next alive counter) and send at ``at_s``."""
        self.send_frame(self.bench_frame(message_name, values), at_s)

    @property
    def bench_readings(self) -> dict[str, float]:
        """The plant's readings as the bench last decoded them from the bus."""
        return dict(self.bench_codec.received)

    # ------------------------------------------------------------------------------ running

    def run(self, duration_s: float) -> int:
        """Run ``duration_s`` more plant seconds; the frames run."""
        return self.loop.run(duration_s=duration_s)

    def summary(self) -> dict[str, Any]:
        return self.loop.summary()

    def close(self) -> dict[str, Any]:
        summary = self.loop.close()
        for bus in self._buses:
            bus.shutdown()
        self._buses.clear()
        return summary

    def __enter__(self) -> VirtualRig:
        return self

    def __exit__(self, *exc: object) -> None:
        if self._buses:
            self.close()
