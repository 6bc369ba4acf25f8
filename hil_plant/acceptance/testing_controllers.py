"""Deliberately bad controllers, to show that the acceptance plans catch what they should.

Each is the reference controller (``hil_plant.controllers.ReferenceController``: same DBC node,
same cycle, same setpoint message) with one defect, usable as ``--controller
hil_plant.acceptance.testing_controllers:<Name>`` or as the pytest plugin's ``--hil-controller``:

==============================  ===================================================================
controller                      defect, and what it should fail
==============================  ===================================================================
``HighGainController``          proportional gain 20x the tuned one (hst 4 mA/(rad/s), cylinder
                                100 %/mm): with the valve's lag and a frame of transport delay the
                                loop limit-cycles: every settling, recovery, steady-state and
                                integral-error criterion fails; the supply pressure limit, the RX
                                supervision and the plant's time to its safe state do not depend
                                on it and pass, and most rise times pass (a stiff loop is fast)
``NoAntiWindupController``      the integral runs on while the valve is saturated (no
                                back-calculation, no clamp): when a load step makes the setpoint
                                unreachable it grows without bound, and when the load goes back
                                the speed surges by 64 rad/s and is late back in the band: the
                                recovery criteria of that step fail, every other step passes
``IgnoresSafeStateController``  keeps integrating while the plant reports Safe, Paused or Fault and
                                does not apply its command: after a command-link loss its integral
                                has wound up and the recovery overshoots (53 % against the
                                reference's 28 %); the steps without a fault pass
==============================  ===================================================================
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from hil_plant.controllers import PidController, PidGains, ReferenceController, reference_loop

if TYPE_CHECKING:
    import can

    from hil_plant.bus.signal_map import SignalMap

__all__ = ["HIGH_GAIN_FACTOR", "HighGainController", "IgnoresSafeStateController", "NoAntiWindupController"]

HIGH_GAIN_FACTOR = 20.0


class HighGainController(ReferenceController):
    """The reference loop with ``HIGH_GAIN_FACTOR`` times its proportional gain."""

    def __init__(
        self,
        plant: str,
        bus: can.BusABC,
        *,
        signal_map: SignalMap | None = None,
        setpoint: float | None = None,
    ) -> None:
        spec = reference_loop(plant)
        spec = spec.with_gains(kp=spec.gains.kp * HIGH_GAIN_FACTOR)
        super().__init__(plant, bus, setpoint=setpoint, spec=spec, signal_map=signal_map)


class WindupPid(PidController):
    """A PID whose integral is neither tracked back nor clamped while the output saturates."""

    def update(
        self, setpoint: float, measurement: float, integrate: bool = True, dt_s: float | None = None
    ) -> float:
        gains = self.gains
        dt = self.sample_s if dt_s is None else dt_s
        error = setpoint - measurement
        last = self._last_measurement
        raw_rate = 0.0 if last is None else (measurement - last) / dt
        self._last_measurement = measurement
        self._derivative += (raw_rate - self._derivative) * dt / (gains.derivative_filter_s + dt)
        unsaturated = gains.kp * error + self.integral - gains.kd * self._derivative
        output = min(max(unsaturated, gains.output_min), gains.output_max)
        if integrate:
            self.integral += gains.ki * error * dt
        self.output = output
        return output


class NoAntiWindupController(ReferenceController):
    """The reference loop with ``WindupPid`` in place of its anti-windup PID."""

    def __init__(
        self,
        plant: str,
        bus: can.BusABC,
        *,
        signal_map: SignalMap | None = None,
        setpoint: float | None = None,
    ) -> None:
        super().__init__(plant, bus, setpoint=setpoint, signal_map=signal_map)
        gains: PidGains = self.spec.gains
        self.pid = WindupPid(gains, self.cycle_s)


class IgnoresSafeStateController(ReferenceController):
    """The reference loop that integrates whatever state the plant reports."""

    def control(self, *args: Any, **kwargs: Any) -> float:
        reported = self.plant_state
        # The reference holds its integral in Safe/Paused/Fault; hiding the state defeats that.
        self.plant_state = None
        try:
            return super().control(*args, **kwargs)
        finally:
            self.plant_state = reported
