"""Actuator faults: the valve does not do what the controller commanded (``on_commands``).

They act on the decoded command before the step (after the RX supervision, so a safe-state valve
command is faulted too: a stuck valve stays stuck when the controller goes quiet), or, where the
model has the parameter, on the valve's own parameters (``on_params``).

===========  =============================================  ========================================
kind         parameters                                     effect
===========  =============================================  ========================================
valve_stuck  [value] (command unit)                         command held at value, or at the command
                                                            applied in the frame before
gain_loss    factor (0..10; < 1 a loss)                     command * (1 + (factor - 1) * level)
dead_band    width (command unit)                           on a command: zero inside +-width,
                                                            shifted by width outside (the model's
                                                            dead band); on ``dead_band_mA`` (hst):
                                                            the model's dead band, widened by width
slow_spool   tau_s on a command; bandwidth_factor (0..1]    a first-order lag tau_s on the command
             on spool_wn_rad_s or valve_tau_s               (bandwidth 1 / (2 pi tau_s)), or the
                                                            spool's own bandwidth scaled
drive_noise  std (command unit)                             command + N(0, level * std), seeded
===========  =============================================  ========================================

``level`` is the ramp (``ramp_s``) from 0 to 1. The loop clips the faulted command into the model's
input range as it clips any command.
"""

from __future__ import annotations

from typing import Any, ClassVar

from hil_plant.faults.base import (
    HOOK_COMMANDS,
    HOOK_PARAMS,
    BuildContext,
    EntrySection,
    FaultFrame,
    FaultKind,
    Param,
    Target,
    current_value,
    interpolate,
)
from hil_plant.models.base import ModelParams
from hil_plant.models.valve import dead_band as valve_dead_band_law

__all__ = ["DeadBand", "DriveNoise", "GainLoss", "SlowSpool", "ValveStuck"]


class ActuatorKind(FaultKind):
    """A fault on one command (model input), applied in ``on_commands``."""

    FAMILY = "actuator"

    def __init__(
        self, target: Target, values: dict[str, float], entry: EntrySection, ctx: BuildContext
    ) -> None:
        super().__init__(target, values, entry, ctx)
        self.name = target.name
        self.hooks = frozenset({HOOK_PARAMS if target.role == "param" else HOOK_COMMANDS})

    @classmethod
    def resolve_target(cls, text: str, ctx: BuildContext) -> Target:
        try:
            return ctx.command(text)
        except ValueError as err:
            # model parameters the kind may target instead of a command (``Rig.fault_targets``)
            params = [name for name in ctx.fault_targets(cls.NAME) if name in ctx.param_names]
            if text in params:
                return ctx.param(text, params)
            if params:
                raise ValueError(f"{err}; or one of the parameters {', '.join(params)}") from None
            raise

    def apply_commands(self, commands: dict[str, float], frame: FaultFrame) -> None:
        value = commands.get(self.name)
        if value is None:
            return
        new = self.actuated(float(value), frame)
        if new != value:
            self.affected += 1
        commands[self.name] = new

    def actuated(self, command: float, frame: FaultFrame) -> float:
        """What the faulty actuator makes of ``command``."""
        return command


class ValveStuck(ActuatorKind):
    NAME = "valve_stuck"
    SUMMARY = "valve held at a position whatever the controller commands"
    PARAMS: ClassVar[dict[str, Param]] = {"value": Param(help="default: the command applied before")}
    BENCH_PARAM = "value"

    def __init__(
        self, target: Target, values: dict[str, float], entry: EntrySection, ctx: BuildContext
    ) -> None:
        super().__init__(target, values, entry, ctx)
        self._held: float | None = None

    def start(self, frame: FaultFrame) -> None:
        self._held = self.values.get("value")
        if self._held is None:
            last = frame.last_commands.get(self.name)
            self._held = float(last) if last is not None else None

    def on_values_changed(self) -> None:
        self._held = self.values.get("value", self._held)

    def actuated(self, command: float, frame: FaultFrame) -> float:
        if self._held is None:
            self._held = command
        return self._held


class GainLoss(ActuatorKind):
    NAME = "gain_loss"
    SUMMARY = "valve gain reduced (worn spool, weak torque motor)"
    PARAMS: ClassVar[dict[str, Param]] = {"factor": Param(required=True, low=0.0, high=10.0)}
    RAMPABLE = True
    BENCH_PARAM = "factor"

    def actuated(self, command: float, frame: FaultFrame) -> float:
        return command * interpolate(1.0, self.values["factor"], frame.level)


# The valve's own law, written once (hil_plant.models.valve, the valve_dead_band effect's form); its
# plain Python body, since the fault runs per frame in Python and a numba call from there costs more.
_dead_band = valve_dead_band_law.py_func


class DeadBand(ActuatorKind):
    NAME = "dead_band"
    SUMMARY = "valve dead band increase"
    PARAMS: ClassVar[dict[str, Param]] = {
        "width": Param(required=True, low=0.0, help="half-width, in the command's unit")
    }
    RAMPABLE = True
    BENCH_PARAM = "width"

    def actuated(self, command: float, frame: FaultFrame) -> float:
        return _dead_band(command, self.values["width"] * frame.level)

    def apply_params(self, values: dict[str, Any], base: ModelParams, frame: FaultFrame) -> None:
        enabled = bool(values.get("dead_band_enabled", getattr(base, "dead_band_enabled", False)))
        nominal = current_value(values, base, self.name) if enabled else 0.0
        values["dead_band_enabled"] = True
        values[self.name] = nominal + self.values["width"] * frame.level
        self.affected += 1


class SlowSpool(ActuatorKind):
    NAME = "slow_spool"
    SUMMARY = "valve bandwidth loss (silted pilot stage, low pilot pressure)"
    PARAMS: ClassVar[dict[str, Param]] = {
        "tau_s": Param(low=0.0, low_inclusive=False, high=10.0, help="lag on a command"),
        "bandwidth_factor": Param(low=0.0, low_inclusive=False, high=1.0, help="on a spool parameter"),
    }
    RAMPABLE = True

    def __init__(
        self, target: Target, values: dict[str, float], entry: EntrySection, ctx: BuildContext
    ) -> None:
        super().__init__(target, values, entry, ctx)
        needed, other = (
            ("bandwidth_factor", "tau_s") if target.role == "param" else ("tau_s", "bandwidth_factor")
        )
        if other in values:
            raise entry.error(other, f"does not apply to target {target.text} (give {needed})")
        if needed not in values:
            raise entry.error(needed, f"missing required number for target {target.text}")
        self.bench_param = needed
        self._lagged: float | None = None

    def start(self, frame: FaultFrame) -> None:
        # Bumpless: the lag starts from the command applied just before.
        last = frame.last_commands.get(self.name)
        self._lagged = float(last) if last is not None else None

    def reset(self) -> None:
        self._lagged = None

    def actuated(self, command: float, frame: FaultFrame) -> float:
        lagged = self._lagged if self._lagged is not None else command
        tau_s = self.values["tau_s"] * frame.level
        # Backward Euler of tau y' = u - y: stable for any tau and frame.
        lagged += (command - lagged) * frame.period_s / (tau_s + frame.period_s)
        self._lagged = lagged
        return lagged

    def apply_params(self, values: dict[str, Any], base: ModelParams, frame: FaultFrame) -> None:
        ratio = interpolate(1.0, self.values["bandwidth_factor"], frame.level)
        nominal = current_value(values, base, self.name)
        # A natural frequency scales with the bandwidth, a time constant inversely.
        values[self.name] = nominal * ratio if self.name.endswith("_rad_s") else nominal / ratio
        self.affected += 1


class DriveNoise(ActuatorKind):
    NAME = "drive_noise"
    SUMMARY = "noise on the drive current (fluctuating amplifier output), seeded"
    PARAMS: ClassVar[dict[str, Param]] = {"std": Param(required=True, low=0.0, help="in the command's unit")}
    RAMPABLE = True
    BENCH_PARAM = "std"

    def actuated(self, command: float, frame: FaultFrame) -> float:
        return command + float(frame.rng.normal(0.0, self.values["std"] * frame.level))
