"""Plant faults: the hydraulics change while the loop runs (``on_params``, no restart).

Each kind changes one model parameter, one of those the rig declares for the kind
(``Rig.fault_targets``; the table shows the shipped rigs'); the injector composes every active entry
on top of the config's parameters, in script order, and hands the loop a new parameter set only when
a value changed (during a ramp, every frame; otherwise once). ``ramp_s`` moves the parameter linearly from
its value before the fault to the faulted value.

============  ===================================  =======================================================
kind          targets                              parameters
============  ===================================  =======================================================
leakage       Ripl_Nsm5, Rlkg_Nsm5 (hst);          leakage_factor (>= 1: the leakage flow at a given
              K1_m3_s_Pa, valve_null_leak_m3_s_Pa  pressure times that) or added_conductance_m3_s_Pa; the
              (cylinder)                           ramp is linear in conductance (1 / R), so in flow
supply_drop   Psupl_Pa (hst); pump_flow_m3_s,      factor | offset | value (parameter's unit)
              relief_crack_Pa (cylinder)
air_in_oil    Kpm_Nm5, Kpp_Nm5 (hst);              factor | offset | value: the effective bulk modulus
              bulk_modulus_Pa (cylinder)           drops with entrained air (factor < 1)
friction      Tst_Nm, Rl_Nms_rad (hst); coulomb_N, factor | offset | value
              viscous_Ns_m (cylinder)
load_change   J_kgm2 (hst); the command            factor | offset | value; on load_mass_kg it acts on the
              load_mass_kg (cylinder)              commanded mass (the bench's LoadMass), before the step
relief_drift  relief_crack_Pa (cylinder),          rate_Pa_s (signed), [max_change_Pa]: the setting walks
              load_valve_crack_Pa (hst)            away at that rate while the fault is active
param         any numeric parameter                factor | offset | value
effect        an effect of the rig's library       set: {parameter: value at full magnitude}; the effect
              (``Rig.effects``: valve_dead_band,   is attached to the rig's equations for the run and
              bulk_modulus, line_dynamics, ...)    its parameters ramp from their null values
============  ===================================  =======================================================

One form of each physics. A law the bare rig lacks (a bulk modulus that falls with pressure through
entrained air, a supply that sags with the flow drawn, line dynamics, a poppet's cracking pressure)
is an effect: ``kind: effect`` attaches the rig library's form, the one the gap diagnosis fits, and
ramps its parameters from their null values. A named kind is a declared alias of that form where an
effect of the library carries its law, and otherwise moves a constant of the rig's own equations,
through the one implementation of a parameter change (:class:`ParamChange`, :class:`Leakage`):

============  =====================================  ===================================================
kind          form                                   why
============  =====================================  ===================================================
dead_band     on the rig's dead band parameter       the same lap law at the same place, the metering
              (hst ``dead_band_mA``): the effect     edges, so an alias (``hil_plant.faults.actuator``):
              ``valve_dead_band``, its width (role   ``width`` ramps the effect's width from its null,
              ``DB_WIDTH``, ``gap_dead_band_mA``)    on top of the config's own dead band. On a command
                                                     it stays an actuator fault: a dead band of the drive
                                                     ahead of the spool's dynamics, not the lap's
leakage       on a leak constant a site of the rig   the same flows of the same law: ``gap_cross_leak_
              binds (hst Ripl, Rlkg; cylinder K1,    factor`` / ``gap_external_leak_factor`` on 1 / R,
              the valve's null leakage): the effect  ``gap_null_leak_factor`` on the null leakage,
              ``leakage_change``                     ``gap_cross_leak_m3_s_Pa`` added to K1, linear in
                                                     conductance from where earlier entries left them
                                                     (``leakage_change.ACTS_ON``); the rig's constant
                                                     stays as configured. On a rig without the effect
                                                     (a package's), the constant itself moves
air_in_oil    the rig's stiffness constant           bulk_modulus carries another law, a stiffness that
                                                     falls with pressure as the air compresses; its
                                                     pressure-free ratio scales every port of the rig at
                                                     once (the hst's motor ports and its loading pump's
                                                     plenum together), where the kind changes one
supply_drop   the rig's supply constant              supply_pressure_droop is a sag with the flow drawn,
                                                     not a lower setting or a weaker pump
friction      the rig's Coulomb / viscous constant   friction_stiction (breakaway above Coulomb, the
                                                     Stribeck curve) and load_friction (hysteresis) are
                                                     other laws
============  =====================================  ===================================================

A faulted value outside the parameter's physical bounds, or one that breaks a relation (supply
above boost pressure), is refused at load with the entry and key; at run time (two faults combined,
a drift without ``max_change_Pa``) the injector keeps the last sound set and counts the problem.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, ClassVar

from hil_plant.config import rig_effects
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
    walked,
)
from hil_plant.models.base import ModelParams

if TYPE_CHECKING:
    from hil_plant.config import PlantConfig

__all__ = [
    "AirInOil",
    "EffectFault",
    "Friction",
    "Leakage",
    "LoadChange",
    "ParamChange",
    "ReliefDrift",
    "SupplyDrop",
]

_CHANGE_PARAMS: dict[str, Param] = {
    "factor": Param(low=0.0, low_inclusive=False, high=1.0e6, help="multiplies the parameter"),
    "offset": Param(help="added, in the parameter's unit"),
    "value": Param(help="the faulted value, in the parameter's unit"),
}


class PlantKind(FaultKind):
    """A fault on one model parameter, applied in ``on_params``."""

    FAMILY = "plant"
    RAMPABLE = True
    #: False: any numeric parameter; True: only those the rig declares for this kind
    #: (``Rig.fault_targets[NAME]``)
    RIG_TARGETS: ClassVar[bool] = True

    def __init__(
        self, target: Target, values: dict[str, float], entry: EntrySection, ctx: BuildContext
    ) -> None:
        super().__init__(target, values, entry, ctx)
        self._bounds = ctx.model.params_type.BOUNDS.get(self.name, (-math.inf, math.inf))

    @classmethod
    def hooks_for(cls, target: Target) -> frozenset[str]:
        return frozenset({HOOK_COMMANDS if target.role == "command" else HOOK_PARAMS})

    @classmethod
    def resolve_target(cls, text: str, ctx: BuildContext) -> Target:
        return ctx.param(text, ctx.fault_targets(cls.NAME) if cls.RIG_TARGETS else None)

    def faulted(self, nominal: float, frame: FaultFrame) -> float:
        """The parameter at full magnitude, from its value without this fault."""
        return nominal

    def modified(self, nominal: float, frame: FaultFrame) -> float:
        return interpolate(nominal, self.faulted(nominal, frame), frame.level)

    def apply_params(self, values: dict[str, Any], base: ModelParams, frame: FaultFrame) -> None:
        values[self.name] = self.modified(current_value(values, base, self.name), frame)
        self.affected += 1


class ParamChange(PlantKind):
    """Set, scale or offset a parameter: the generic plant kind, and the named kinds that move one
    constant of the rig's own equations (:func:`rig_constant_kind`)."""

    NAME = "param"
    SUMMARY = "any numeric model parameter changed at run time"
    RIG_TARGETS = False
    PARAMS: ClassVar[dict[str, Param]] = _CHANGE_PARAMS
    ONE_OF: ClassVar[tuple[str, ...]] = ("factor", "offset", "value")

    def __init__(
        self, target: Target, values: dict[str, float], entry: EntrySection, ctx: BuildContext
    ) -> None:
        super().__init__(target, values, entry, ctx)
        self.mode = next(key for key in self.ONE_OF if key in values)
        self.bench_param = self.mode

    def faulted(self, nominal: float, frame: FaultFrame) -> float:
        if self.mode == "factor":
            return nominal * self.values["factor"]
        if self.mode == "offset":
            return nominal + self.values["offset"]
        return self.values["value"]


def rig_constant_kind(class_name: str, name: str, summary: str) -> type[ParamChange]:
    """A named kind that moves one of the constants the rig declares for it (``Rig.fault_targets``),
    by factor, offset or value: a :class:`ParamChange` under the kind's name."""
    doc = f"{summary}: a constant of the rig's equations changed (``Rig.fault_targets[{name!r}]``)."
    declared = {"NAME": name, "SUMMARY": summary, "RIG_TARGETS": True, "__doc__": doc}
    made = type(class_name, (ParamChange,), declared)
    made.__module__ = __name__
    return made


SupplyDrop = rig_constant_kind(
    "SupplyDrop", "supply_drop", "supply pressure drop (hst), weak pump or relief set low (cylinder)"
)
AirInOil = rig_constant_kind("AirInOil", "air_in_oil", "effective bulk modulus drop from entrained air")
Friction = rig_constant_kind("Friction", "friction", "friction increase (Coulomb / stiction or viscous)")


class LoadChange(ParamChange):
    """Load inertia (a parameter) or the commanded load mass (an input) changed."""

    NAME = "load_change"
    SUMMARY = "load inertia or mass change"

    @classmethod
    def resolve_target(cls, text: str, ctx: BuildContext) -> Target:
        # the rig's targets for this kind may name commands (a commanded load mass) and parameters
        targets = ctx.fault_targets(cls.NAME)
        commands = [name for name in targets if name in ctx.command_names()]
        if text in commands:
            return ctx.command(text)
        try:
            return ctx.param(text, [name for name in targets if name not in commands])
        except ValueError as err:
            if commands:
                raise ValueError(f"{err}; or the command {', '.join(commands)}") from None
            raise

    def apply_commands(self, commands: dict[str, float], frame: FaultFrame) -> None:
        value = commands.get(self.name)
        if value is None:
            return
        commands[self.name] = self.modified(float(value), frame)
        self.affected += 1


class Leakage(PlantKind):
    """More leakage: a resistance falls or a conductance rises, ramped linearly in conductance.

    On a rig that carries the library's ``leakage_change`` effect at the site that binds the target
    (``hil_plant.effects.leakage_change.ACTS_ON``: the hst's Ripl and Rlkg, the cylinder's K1 and
    valve null leakage), the fault is that effect: its factor on the target's conductance (or the
    conductance it adds) moves from its current value, and the rig's own constant stays as the
    config has it. On a rig without it (a package's rig), the fault moves the constant itself."""

    NAME = "leakage"
    SUMMARY = "internal or external leakage increase"
    PARAMS: ClassVar[dict[str, Param]] = {
        "leakage_factor": Param(low=1.0, high=1.0e6, help="leakage flow times this"),
        "added_conductance_m3_s_Pa": Param(low=0.0, high=1.0, help="leakage conductance added"),
    }
    ONE_OF: ClassVar[tuple[str, ...]] = ("leakage_factor", "added_conductance_m3_s_Pa")
    #: the effect a leakage of a bound quantity is
    EFFECT_ID: ClassVar[str] = "leakage_change"

    @classmethod
    def alias_of(cls, target_name: Any, config: PlantConfig) -> tuple[str, str] | None:
        """(the effect parameter's role, ``factor`` or ``added``) that a leakage of the rig's
        constant ``target_name`` is on this rig, or None where the rig does not carry the effect
        at a site that binds it."""
        from hil_plant.effects.leakage_change import ACTS_ON

        rig = config.rig
        if rig.effects is None or not isinstance(target_name, str):
            return None
        module = rig_effects(rig, config.path)
        attachment = next((a for a in module.ATTACHMENTS if a.effect_id == cls.EFFECT_ID), None)
        if attachment is None:
            return None
        composed = module.library()
        fields = composed.model.params_type.field_names()
        if target_name not in fields:
            return None
        declared = {param.role for param in attachment.params}
        for role, (site_role, how) in ACTS_ON.items():
            if role in declared and composed.index.get(site_role) == fields.index(target_name):
                return role, how
        return None

    @classmethod
    def effects_for(cls, data: Mapping[str, Any], config: PlantConfig) -> tuple[str, ...]:
        target = data.get("target")
        listed = target in config.rig.fault_targets.get(cls.NAME, ())
        return (cls.EFFECT_ID,) if listed and cls.alias_of(target, config) is not None else ()

    def __init__(
        self, target: Target, values: dict[str, float], entry: EntrySection, ctx: BuildContext
    ) -> None:
        super().__init__(target, values, entry, ctx)
        # Resistances (N s/m^5) carry the leakage as 1 / R; conductances (m^3/(s Pa)) directly.
        self.is_resistance = self.name.endswith("_Nsm5")
        self.mode = next(key for key in self.ONE_OF if key in values)
        self.bench_param = self.mode
        nominal = float(getattr(ctx.base_params, self.name))
        if self.mode == "leakage_factor" and not self.is_resistance and nominal == 0.0:
            raise entry.error(
                "leakage_factor",
                f"{self.name} is 0 in this config: a factor adds no leakage (give added_conductance_m3_s_Pa)",
            )
        self.conductance = 1.0 / nominal if self.is_resistance else nominal
        self.alias = self.alias_of(self.name, ctx.config) if self.EFFECT_ID in ctx.config.effects else None
        if self.alias is not None and self.alias[1] == "factor" and self.conductance == 0.0:
            self.alias = None  # a conductance added to none is no factor: the constant itself moves
        self.effect_param = ""
        if self.alias is not None:
            params = ctx.attachment(self.EFFECT_ID).params
            self.effect_param = next(param.name for param in params if param.role == self.alias[0])

    def modified(self, nominal: float, frame: FaultFrame) -> float:
        conductance = 1.0 / nominal if self.is_resistance else nominal
        if self.mode == "leakage_factor":
            faulted = conductance * self.values["leakage_factor"]
        else:
            faulted = conductance + self.values["added_conductance_m3_s_Pa"]
        conductance = interpolate(conductance, faulted, frame.level)
        return 1.0 / conductance if self.is_resistance else conductance

    def apply_params(self, values: dict[str, Any], base: ModelParams, frame: FaultFrame) -> None:
        if self.alias is None:
            super().apply_params(values, base, frame)
            return
        # the effect's factor on the config's conductance (or the conductance it adds), from where
        # earlier entries left it, to where this one takes the leakage
        current = current_value(values, base, self.effect_param)
        if self.alias[1] == "factor":
            if self.mode == "leakage_factor":
                full = current * self.values["leakage_factor"]
            else:
                full = current + self.values["added_conductance_m3_s_Pa"] / self.conductance
        elif self.mode == "leakage_factor":
            full = current + self.conductance * (self.values["leakage_factor"] - 1.0)
        else:
            full = current + self.values["added_conductance_m3_s_Pa"]
        values[self.effect_param] = interpolate(current, full, frame.level)
        self.affected += 1


class ReliefDrift(PlantKind):
    """A relief valve setting that walks away (spring fatigue, temperature)."""

    NAME = "relief_drift"
    SUMMARY = "relief valve setting drifting at a rate"
    PARAMS: ClassVar[dict[str, Param]] = {
        "rate_Pa_s": Param(required=True, low=-1.0e9, high=1.0e9, help="signed, Pa per second"),
        "max_change_Pa": Param(low=0.0, low_inclusive=False, help="largest change from the setting"),
    }
    RAMPABLE = False
    BENCH_PARAM = "rate_Pa_s"

    def modified(self, nominal: float, frame: FaultFrame) -> float:
        change = walked(self.values["rate_Pa_s"], frame.elapsed_s, self.values.get("max_change_Pa"))
        low, high = self._bounds
        # Without a limit the walk stops at the parameter's physical bound, never beyond it.
        return max(low, min(high, nominal + change))

    def full_params(self, base: ModelParams) -> dict[str, Any] | None:
        limit = self.values.get("max_change_Pa")
        rate = self.values["rate_Pa_s"]
        if limit is None or rate == 0.0:
            return None  # bounded at run time by the parameter's physical range
        frame = FaultFrame(t_s=limit / abs(rate), started_s=0.0)
        values: dict[str, Any] = {}
        self.apply_params(values, base, frame)
        self.affected = 0
        return values


class EffectFault(PlantKind):
    """An effect of the rig's library (``Rig.effects``) switched on and ramped at run time.

    ``target`` is the effect's id; ``set`` maps its parameters (the names the rig declares, e.g.
    ``gap_dead_band_mA``) to their values at full magnitude; each moves from its null value, linearly
    over ``ramp_s``. The script attaches the effect to the rig's equations before the run starts
    (``FaultScript.effects``): the same form and parameters the gap diagnosis fits.
    """

    NAME = "effect"
    SUMMARY = "an effect of the rig's library (dead band, air in oil, line dynamics, ...) switched on"
    EXTRA_KEYS: ClassVar[frozenset[str]] = frozenset({"set"})

    @classmethod
    def effects_for(cls, data: Mapping[str, Any], config: PlantConfig) -> tuple[str, ...]:
        target = data.get("target")
        return (target,) if isinstance(target, str) else ()

    @classmethod
    def resolve_target(cls, text: str, ctx: BuildContext) -> Target:
        if text not in ctx.config.effects:
            attached = ", ".join(ctx.config.effects) or "none"
            raise ValueError(f"effect {text!r} is not attached to this run (attached: {attached})")
        return Target(text, "param", text)

    def __init__(
        self, target: Target, values: dict[str, float], entry: EntrySection, ctx: BuildContext
    ) -> None:
        super().__init__(target, values, entry, ctx)
        declared = {param.name: param for param in ctx.attachment(target.name).params if not param.boolean}
        section = entry.section("set")
        section.check_keys(set(declared))
        if not section.data:
            raise entry.error("set", f"give the effect's parameters to change ({', '.join(declared)})")
        self.nulls: dict[str, float] = {}
        for key in section.data:
            param = declared[key]
            values[key] = section.number(key, low=param.low, high=param.high)
            self.nulls[key] = float(param.null)

    def apply_params(self, values: dict[str, Any], base: ModelParams, frame: FaultFrame) -> None:
        for key, null in self.nulls.items():
            values[key] = interpolate(null, self.values[key], frame.level)
        self.affected += 1
