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
                                                            shifted by width outside (the valve's
                                                            lap law, on the drive); on ``dead_band_mA``
                                                            (hst): the valve_dead_band effect's lap,
                                                            width wider than the config's dead band
slow_spool   tau_s on a command; bandwidth_factor (0..1]    a first-order lag tau_s on the command
             on spool_wn_rad_s or valve_tau_s               (bandwidth 1 / (2 pi tau_s)), or the
                                                            spool's own bandwidth scaled
drive_noise  std (command unit)                             command + N(0, level * std), seeded
===========  =============================================  ========================================

``level`` is the ramp (``ramp_s``) from 0 to 1. The loop clips the faulted command into the model's
input range as it clips any command.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, ClassVar

from hil_plant.faults.base import (
    HOOK_COMMANDS,
    HOOK_PARAMS,
    BuildContext,
    EntrySection,
    FaultFrame,
    FaultKind,
    HoldingKind,
    NoiseKind,
    Param,
    Target,
    current_value,
    interpolate,
)
from hil_plant.models.base import ModelParams
from hil_plant.models.valve import dead_band as valve_dead_band_law

if TYPE_CHECKING:
    from hil_plant.config import PlantConfig

__all__ = ["DeadBand", "DriveNoise", "GainLoss", "SlowSpool", "ValveStuck"]


class ActuatorKind(FaultKind):
    """A fault on one command (model input), applied in ``on_commands``."""

    FAMILY = "actuator"

    @classmethod
    def hooks_for(cls, target: Target) -> frozenset[str]:
        return frozenset({HOOK_PARAMS if target.role == "param" else HOOK_COMMANDS})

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
        self.change_signal(commands, frame, self.actuated)

    def actuated(self, command: float, frame: FaultFrame) -> float:
        """What the faulty actuator makes of ``command``."""
        return command


class ValveStuck(HoldingKind, ActuatorKind):
    NAME = "valve_stuck"
    SUMMARY = "valve held at a position whatever the controller commands"
    PARAMS: ClassVar[dict[str, Param]] = {"value": Param(help="default: the command applied before")}

    def previous(self, frame: FaultFrame) -> Mapping[str, float]:
        return frame.last_commands

    def actuated(self, command: float, frame: FaultFrame) -> float:
        return self.held(command, frame)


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
    """On a command: the drive's dead band, ahead of the spool's dynamics (the lap's law on the
    command). On the rig's dead band parameter (``Rig.fault_targets["dead_band"]``): an alias of the
    library's ``valve_dead_band`` effect, the lap at the metering edges, whose width moves from its
    null value by ``width`` on top of the config's own dead band."""

    NAME = "dead_band"
    SUMMARY = "valve dead band increase"
    PARAMS: ClassVar[dict[str, Param]] = {
        "width": Param(required=True, low=0.0, help="half-width, in the command's unit")
    }
    RAMPABLE = True
    BENCH_PARAM = "width"
    #: the effect a parameter target is an alias of, and the role of its lap's half-width
    EFFECT_ID: ClassVar[str] = "valve_dead_band"
    WIDTH_ROLE: ClassVar[str] = "DB_WIDTH"

    @classmethod
    def effects_for(cls, data: Mapping[str, Any], config: PlantConfig) -> tuple[str, ...]:
        target = data.get("target")
        rig = config.rig
        params = rig.model.params_type.field_names()
        on_param = target in rig.fault_targets.get(cls.NAME, ()) and target in params
        return (cls.EFFECT_ID,) if on_param else ()

    def __init__(
        self, target: Target, values: dict[str, float], entry: EntrySection, ctx: BuildContext
    ) -> None:
        super().__init__(target, values, entry, ctx)
        self.width_name = ""
        if target.role == "param":
            params = ctx.attachment(self.EFFECT_ID).params
            self.width_name = next(param.name for param in params if param.role == self.WIDTH_ROLE)

    def actuated(self, command: float, frame: FaultFrame) -> float:
        return _dead_band(command, self.values["width"] * frame.level)

    def apply_params(self, values: dict[str, Any], base: ModelParams, frame: FaultFrame) -> None:
        nominal = current_value(values, base, self.width_name)
        values[self.width_name] = nominal + self.values["width"] * frame.level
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


class DriveNoise(NoiseKind, ActuatorKind):
    NAME = "drive_noise"
    SUMMARY = "noise on the drive current (fluctuating amplifier output), seeded"
    PARAMS: ClassVar[dict[str, Param]] = {"std": Param(required=True, low=0.0, help="in the command's unit")}

    def actuated(self, command: float, frame: FaultFrame) -> float:
        return self.noisy(command, frame)
