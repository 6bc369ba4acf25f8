"""Reference controllers: a PID with anti-windup, and a controller node that speaks only the DBC.

``PidController`` is the algorithm, free of CAN and of time sources (the simple-pid habits):

    e      = r - y
    P      = Kp e
    D      = -Kd dy_f/dt           derivative on measurement: a setpoint step gives no kick
    dy_f   = first-order low-pass of dy/dt, time constant derivative_filter_s (backward Euler)
    v      = P + I - D_term
    u      = sat(v, output_min, output_max)
    I     += Ki e dt + (u - v) dt / Tt       back-calculation anti-windup (Tt = tracking_s)

``I`` is kept in output units, so a change of ``Ki`` between samples does not bump the output, and
it is also clamped to the output range as a backstop. The sample time is fixed: the controller runs
on a fixed-rate schedule (the command message's ``GenMsgCycleTime``), so ``dt`` is the cycle, not a
measured interval that jitter would corrupt.

``ReferenceController`` is one controller node on a CAN bus: it decodes the plant's readings (and
the test bench's setpoint message) with ``ControllerCodec`` and sends its valve command with alive
counter and CRC. ``step(t_s)`` does one cycle when one is due, so the node works three ways: stepped
by ``tools/reference_controller.py`` on a ``FixedRateScheduler`` with ``WallClock`` (a separate
process), stepped in its own thread (``hil-plant bench loop``), or stepped by the plant loop as a
peer in lockstep simulated time (tests, ``hil-plant run --simulated-time``).

Gains, tuned once on the shipped configs (closed loop over the DBC at 1 kHz, checked with up to
three frames of extra transport delay; each rig declares its loop as ``Rig.reference_loop``):

=========  ==========================  =====================  ==================================
plant      loop                        gains                  result on the model
=========  ==========================  =====================  ==================================
hst        speed -> valve_current_mA   Kp 0.2 mA/(rad/s),     36 -> 50 rad/s: 90 % in 0.15 s,
           (PI)                        Ki 4 mA/(rad/s s),     within 2 % in 0.25 s, no overshoot
                                       Kd 0, Tt 0.05 s
cylinder   position -> valve_cmd_pct   Kp 5 %/mm,             100 -> 120 mm: 90 % in 0.07 s,
           (PID)                       Ki 2 %/(mm s),         within 2 % in 0.1 s, 1.5 %
                                       Kd 0.05 % s/mm,        overshoot (1 kg load)
                                       filter 2 ms, Tt 0.05 s
mts_press  position ->                 Kp 1 mm/mm,            0 -> 1 mm: 90 % in 0.052 s,
           position_cmd_mm (outer PI;  Ki 40 mm/(mm s),       within 2 % in 0.10 s, 0.04 %
           the press closes its own    Tt 0.05 s              overshoot; the PI's zero near the
           loop)                                              press's dominant pole (48 rad/s)
=========  ==========================  =====================  ==================================
"""

from __future__ import annotations

import math
from typing import Any

import can

from hil_plant.bus.codec import ControllerCodec
from hil_plant.bus.plant_maps import (
    PLANT_STATE_FAULT,
    PLANT_STATE_PAUSED,
    PLANT_STATE_SAFE,
    default_signal_map,
)
from hil_plant.bus.signal_map import SignalMap
from hil_plant.errors import ConfigError
from hil_plant.rigs import get_rig
from hil_plant.rigs.spec import ControlLoopSpec, PidGains

__all__ = [
    "ControlLoopSpec",
    "PidController",
    "PidGains",
    "ReferenceController",
    "reference_loop",
]


class PidController:
    """A discrete PID on a fixed sample time (module docstring for the law)."""

    __slots__ = ("_derivative", "_last_measurement", "gains", "integral", "output", "sample_s")

    def __init__(self, gains: PidGains, sample_s: float) -> None:
        if not (math.isfinite(sample_s) and sample_s > 0.0):
            raise ValueError(f"sample_s must be > 0, got {sample_s!r}")
        self.gains = gains
        self.sample_s = float(sample_s)
        self.integral = 0.0
        self.output = 0.0
        self._derivative = 0.0
        self._last_measurement: float | None = None

    def reset(self, output: float = 0.0) -> None:
        """Forget the past; the next output continues from ``output`` (bumpless restart)."""
        gains = self.gains
        self.integral = min(max(output, gains.output_min), gains.output_max)
        self.output = self.integral
        self._derivative = 0.0
        self._last_measurement = None

    def update(
        self, setpoint: float, measurement: float, integrate: bool = True, dt_s: float | None = None
    ) -> float:
        """One sample: the saturated output. ``integrate=False`` holds the integral (tracking mode,
        e.g. while the plant does not apply the command). ``dt_s`` overrides the sample time for
        this sample only: the caller knows that its fixed-rate schedule skipped samples."""
        gains = self.gains
        dt = self.sample_s if dt_s is None else dt_s
        error = setpoint - measurement
        last = self._last_measurement
        raw_rate = 0.0 if last is None else (measurement - last) / dt
        self._last_measurement = measurement
        # Backward-Euler low-pass of the measured rate: stable for any filter constant.
        self._derivative += (raw_rate - self._derivative) * dt / (gains.derivative_filter_s + dt)
        unsaturated = gains.kp * error + self.integral - gains.kd * self._derivative
        output = min(max(unsaturated, gains.output_min), gains.output_max)
        if integrate:
            integral = self.integral + gains.ki * error * dt
            integral += (output - unsaturated) * dt / gains.tracking_s
            self.integral = min(max(integral, gains.output_min), gains.output_max)
        self.output = output
        return output


def reference_loop(plant: str) -> ControlLoopSpec:
    """Rig ``plant``'s reference loop (``Rig.reference_loop``); a ConfigError when it has none."""
    loop = get_rig(plant).reference_loop
    if loop is None:
        raise ConfigError("plant", f"rig {plant!r} declares no reference control loop")
    return loop


# Plant states in which the plant does not apply the controller's command: the integral is held.
_NOT_APPLYING = frozenset((PLANT_STATE_PAUSED, PLANT_STATE_SAFE, PLANT_STATE_FAULT))


class ReferenceController:
    """One reference controller node on ``bus``, speaking only the DBC (module docstring)."""

    #: Longest interval one PID sample integrates over, in command cycles.
    MAX_CYCLES_PER_SAMPLE = 20

    def __init__(
        self,
        plant: str,
        bus: can.BusABC,
        *,
        setpoint: float | None = None,
        spec: ControlLoopSpec | None = None,
        signal_map: SignalMap | None = None,
    ) -> None:
        if spec is None:
            spec = reference_loop(plant)
        self.spec = spec
        self.bus = bus
        self.codec = ControllerCodec(signal_map if signal_map is not None else default_signal_map(plant))
        command_messages = [
            name
            for name in self.codec.tx_message_names
            if any(
                ref.canonical_name == spec.command_name
                for ref in self.codec.signal_map.signals_of_message(name)
            )
        ]
        if not command_messages:
            raise ValueError(f"the signal map sends no {spec.command_name}")
        self.command_message = command_messages[0]
        cycle_ms = self.codec.tx_cycle_times_ms()[self.command_message]
        # An event-only command message would leave the plant's RX supervision without a rhythm.
        self.cycle_s = (cycle_ms or 1.0) / 1000.0
        self.pid = PidController(spec.gains, self.cycle_s)
        self.cli_setpoint = spec.default_setpoint if setpoint is None else float(setpoint)
        self.setpoint = self.cli_setpoint
        self.setpoint_from_bus = False
        self.measurement: float | None = None
        self.plant_state: int | None = None
        self.command = 0.0
        self.frames_received = 0
        self.frames_accepted = 0
        self.frames_sent = 0
        self.send_errors = 0
        self.receive_errors = 0
        self.cycles = 0
        self._next_due_s: float | None = None
        self._last_control_s: float | None = None
        self._measurement_messages = frozenset(
            ref.message_name
            for ref in self.codec.signal_map.signals.values()
            if ref.canonical_name == spec.measurement_name
        )
        self._setpoint_messages = frozenset(
            ref.message_name
            for ref in self.codec.signal_map.signals.values()
            if ref.canonical_name == spec.setpoint_name
        )
        self._status_messages = frozenset(
            ref.message_name
            for ref in self.codec.signal_map.signals.values()
            if ref.canonical_name == "plant_state"
        )

    def poll(self) -> int:
        """Read every frame waiting on the bus, without blocking; the number read."""
        codec = self.codec
        received = codec.received
        count = 0
        while True:
            try:
                frame = self.bus.recv(timeout=0.0)
            except (can.CanError, OSError, ValueError):
                self.receive_errors += 1
                break
            if frame is None:
                break
            count += 1
            name = codec.decode(frame)
            if name is None:
                continue
            self.frames_accepted += 1
            if name in self._measurement_messages:
                self.measurement = received[self.spec.measurement_name]
            if name in self._setpoint_messages:
                self.setpoint = received[self.spec.setpoint_name]
                self.setpoint_from_bus = True
            if name in self._status_messages:
                self.plant_state = int(received["plant_state"])
        self.frames_received += count
        return count

    def control(self, timestamp_s: float = 0.0, dt_s: float | None = None) -> float:
        """One control cycle on the newest readings: compute and send the command; the command.

        ``dt_s`` is the time since the last cycle when it was not one cycle (skipped cycles)."""
        self.cycles += 1
        if self.measurement is None:
            # Nothing measured yet: command the valve's safe value and keep the PID fresh.
            self.pid.reset(0.0)
            command = 0.0
        else:
            applying = self.plant_state not in _NOT_APPLYING
            command = self.pid.update(self.setpoint, self.measurement, integrate=applying, dt_s=dt_s)
        self.command = command
        frame = self.codec.encode_message(
            self.command_message, {self.spec.command_name: command}, timestamp=timestamp_s
        )
        try:
            self.bus.send(frame, timeout=0.0)
        except (can.CanError, OSError, ValueError):
            self.send_errors += 1
        else:
            self.frames_sent += 1
        return command

    def step(self, t_s: float) -> None:
        """Peer entry point: read the bus; run one control cycle if one is due at ``t_s``.

        Cycles are due on the grid ``t0 + n * cycle_s`` from the first call; after a stall (or
        when stepped by a slower loop) the grid re-aligns to ``t_s`` instead of bursting catch-up
        commands, and the PID integrates over the time that really passed, up to
        ``MAX_CYCLES_PER_SAMPLE`` cycles (a long stall must not dump its error into the integral
        at once).
        """
        self.poll()
        due = self._next_due_s
        # A nanosecond of slack: a plant loop at 2 kHz reaches 0.001 s as 2 * 0.0005 exactly or
        # one rounding below it.
        if due is not None and t_s + 1e-9 < due:
            return
        last = self._last_control_s
        dt_s = None
        if last is not None and t_s - last > 1.5 * self.cycle_s:
            dt_s = min(t_s - last, self.MAX_CYCLES_PER_SAMPLE * self.cycle_s)
        self.control(t_s, dt_s)
        self._last_control_s = t_s
        if due is None or t_s - due >= self.cycle_s:
            self._next_due_s = t_s + self.cycle_s
        else:
            self._next_due_s = due + self.cycle_s

    __call__ = step

    def setpoints(self) -> dict[str, float]:
        """The setpoint it follows, by the reading it is for (the plant loop's status line shows it)."""
        return {self.spec.measurement_name: float(self.setpoint)}

    def summary(self) -> dict[str, Any]:
        """JSON-ready counters and the last values."""
        return {
            "plant": self.spec.plant,
            "command_name": self.spec.command_name,
            "measurement_name": self.spec.measurement_name,
            "setpoint": self.setpoint,
            "setpoint_from_bus": self.setpoint_from_bus,
            "measurement": self.measurement,
            "command": self.command,
            "cycle_s": self.cycle_s,
            "cycles": self.cycles,
            "frames_sent": self.frames_sent,
            "frames_received": self.frames_received,
            "frames_accepted": self.frames_accepted,
            "send_errors": self.send_errors,
            "receive_errors": self.receive_errors,
            "codec": self.codec.counters.as_dict(),
            "gains": {
                "kp": self.spec.gains.kp,
                "ki": self.spec.gains.ki,
                "kd": self.spec.gains.kd,
            },
        }
