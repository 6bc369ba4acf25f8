"""What a rig declares: one record of every fact the emulator needs to know about it.

A rig is one package (``hil_plant/rigs/<name>/`` for the shipped ones, any importable package for a
user's): its parameters and equations (a :class:`~hil_plant.models.base.PlantModel`), and one
:class:`Rig` that holds everything keyed by rig elsewhere: the canonical inputs and readings (from
the model), the default DBC signal map, the reference control loop, the status line's fields, the
shipped config, the solver's sub-steps, the parameters plant faults may change, what the gap
diagnosis re-fits and how it tags regimes, and the scenarios of the benchmarks and the papers'
reproduction. The runtime, the bus layer, faults, acceptance and the gap diagnosis read a rig only
through this record.

A new rig must provide (the extension contract; ``hil_plant.rigs`` lists how to register it):

1. ``name``: the name configs give as ``plant:``; lower case, unique among the rigs found.
2. ``model``: a ``PlantModel`` whose ``input_names`` and ``output_names`` are canonical names with
   their unit in the name (``p_a_bar``, ``valve_cmd_pct``); its ``params_type`` a frozen
   ``ModelParams`` dataclass with SI units in the field names and ``BOUNDS``.
3. ``config``: the rig's default plant config (YAML, ``hil_plant.config``): a file name under the
   shipped ``configs/`` for a rig of hil_plant, an absolute path for a rig from another package.
4. ``signal_map``: canonical name -> ``Message.Signal`` for its commands, readings and setpoints,
   in the format of ``hil_plant.bus.signal_map``, valid against ``dbc`` (an absolute path to the
   rig's own DBC, or None for the shipped ``dbc/hil_plant.dbc``). The status and test-bench
   signals (``PlantStatus``, ``PlantControl``, ``FaultTrigger``) are added by the bus layer when the
   rig's map leaves them out and its DBC carries them.
5. Optional, each with a safe default: ``reference_loop`` (no in-process controller without it),
   ``status_fields``, ``substeps``, ``fault_targets``, ``diagnosis``, ``effects``,
   ``bench_scenarios``, ``reproduce``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

from hil_plant.models.base import PlantModel

__all__ = [
    "ControlLoopSpec",
    "DiagnosisSpec",
    "NominalParam",
    "PidGains",
    "RegimeSpec",
    "Reproduction",
    "Rig",
    "StatusField",
]


@dataclass(frozen=True)
class PidGains:
    """Gains and limits of a PID, in the units of its measurement (m) and output (u).

    ``kp`` in u/m, ``ki`` in u/(m s), ``kd`` in u s/m; ``derivative_filter_s`` is the low-pass time
    constant of the measured derivative; ``tracking_s`` the anti-windup tracking time Tt.
    """

    kp: float
    ki: float = 0.0
    kd: float = 0.0
    output_min: float = -math.inf
    output_max: float = math.inf
    derivative_filter_s: float = 2.0e-3
    tracking_s: float = 0.05

    def __post_init__(self) -> None:
        for name in ("kp", "ki", "kd", "derivative_filter_s", "tracking_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
        if not self.output_min < self.output_max:
            raise ValueError("output_min must be below output_max")
        if self.tracking_s <= 0.0:
            raise ValueError("tracking_s must be > 0")


@dataclass(frozen=True)
class ControlLoopSpec:
    """Which signals a rig's reference loop closes, by canonical name, and its tuned gains."""

    plant: str
    command_name: str
    measurement_name: str
    setpoint_name: str
    default_setpoint: float
    gains: PidGains

    def with_gains(self, **changes: float) -> ControlLoopSpec:
        return replace(self, gains=replace(self.gains, **changes))


@dataclass(frozen=True)
class StatusField:
    """One field of the live status line: a command or reading by canonical name, its label and unit,
    and the decimals it is shown with (``speed 49.99 rad/s``)."""

    name: str
    label: str
    unit: str
    digits: int = 2


@dataclass(frozen=True)
class RegimeSpec:
    """How the gap diagnosis tags the operating regimes of a rig from its measured signals."""

    speed_signal: str | None  # a measured speed; None: differentiate position_signal
    position_signal: str | None
    command_inputs: tuple[str, ...]  # inputs whose steps start a transient
    settle_s: float  # how long a transient lasts after a step
    # (signal or input, low, high): the plant is saturated where the value leaves [low, high]
    saturation: tuple[tuple[str, float, float], ...] = ()
    low_speed_fraction: float = 0.1  # |speed| below this fraction of its 98th percentile is low


@dataclass(frozen=True)
class NominalParam:
    """A nominal parameter re-fitted for drift: bounds relative to the config's value (log scale),
    or absolute bounds for a parameter whose nominal value may be zero (linear scale)."""

    name: str
    unit: str
    rel_low: float = 1.0  # value may go down to value * rel_low
    rel_high: float = 1.0
    abs_low: float | None = None
    abs_high: float | None = None


@dataclass(frozen=True)
class DiagnosisSpec:
    """What the gap diagnosis needs of a rig beyond its equations.

    ``library`` names the module:attribute of the rig's diagnosis set-up, a function
    ``library(rig, spec)`` in the rig's own package (``hil_plant.rigs.<rig>.gap:library``,
    ``rotary_rig.gap:library``) that returns its ``hil_plant.gap.plants.GapPlant`` (the model with
    its effects and their fit parameters, what its logs measure at a run's start, its fit budgets),
    built with ``hil_plant.gap.plants.library_plant``; imported only when a diagnosis runs.
    """

    library: str
    required_inputs: tuple[str, ...]
    nominal: tuple[NominalParam, ...]
    regimes: RegimeSpec


@dataclass(frozen=True)
class Reproduction:
    """The rig's paper studies for ``hil-plant reproduce``: a module with ``STUDIES`` and
    ``make_context(plant)`` (``hil_plant.reproduce.papers``)."""

    studies: str
    paper: str
    preroll_s: float = 0.0  # simulated at the first input before each study's run starts


@dataclass(frozen=True)
class Rig:
    """Everything hil_plant knows about one rig (module docstring: the extension contract)."""

    name: str
    summary: str
    model: PlantModel
    config: str
    signal_map: Mapping[str, Any]
    dbc: str | None = None
    reference_loop: ControlLoopSpec | None = None
    status_fields: tuple[StatusField, ...] = ()
    substeps: int = 3
    # fault kind (hil_plant.faults) -> the parameters it may change on this rig
    fault_targets: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    diagnosis: DiagnosisSpec | None = None
    # the module of the effects the rig carries (``ATTACHMENTS``, ``attach(ids)``, ``library()``;
    # hil_plant.rigs.hst.effects): what fault scripts and acceptance plans may attach at run time
    effects: str | None = None
    # scenario files under configs/scenarios (or absolute) that ``hil-plant bench solver`` times:
    # a piecewise-constant command and one that changes every frame
    bench_scenarios: tuple[str, ...] = ()
    reproduce: Reproduction | None = None
    # where the rig comes from: "hil_plant" for the shipped ones, else the distribution that
    # registered it (filled in by the registry)
    origin: str = "hil_plant"

    @property
    def acceptance_signal(self) -> str:
        """The reading an acceptance plan judges by default: the reference loop's measurement."""
        if self.reference_loop is not None:
            return self.reference_loop.measurement_name
        return self.model.output_names[0]

    def setpoint_of(self, signal: str) -> str | None:
        """The setpoint (a signal-map ``setpoints`` name) that commands ``signal``, if any."""
        loop = self.reference_loop
        if loop is not None and loop.measurement_name == signal:
            return loop.setpoint_name
        return None
