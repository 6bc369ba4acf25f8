"""Campaign specs (YAML): a rig, the axes, and what each point produces.

::

    name: hst_tolerance_mc                # default: the file's stem
    description: the reference PI over the hst rig's tolerance band
    seed: 2026                            # every draw follows from it and the point's index
    config: hst                           # plant config or rig name (acceptance: the plan's by default)
    produce: acceptance                   # acceptance | simulate | diagnose
    acceptance:                           # produce: acceptance
      plan: ../acceptance/hst_speed.yaml
      controller: reference               # module:object, or reference
      plots: true                         # failing points' reports with their plots
    simulate:                             # produce: simulate
      scenario: ../scenarios/hst_current_step.yaml    # optional
      duration_s: 0.5
      readings: [speed_rad_s]             # summarised (final, mean, min, max); default: all
    diagnose:                             # produce: diagnose
      measured: [fit_run.csv, held_out_run.csv]
      held_out_fraction: 0.4
    axes:                                 # every axis is optional; the points are their product
      plans: [a.yaml, b.yaml]             # acceptance: one plan per value (instead of acceptance.plan)
      scenarios: [a.yaml, b.yaml]         # simulate: one scenario per value
      logs: [[a.csv], [b.csv, c.csv]]     # diagnose: one set of logs per value
      controllers: [reference, my_pkg.ctl:Controller]
      faults: [null, ../faults/hst_motor_leak.yaml]   # null: no fault script
      grid:                               # the product of every variable's values
        Rpl: {values: [5.0e9, 6.0e10], sets: Rpl_Nsm5}
        J: {from: 0.8, to: 1.2, count: 3, spacing: linear, scales: [J_kgm2]}
      monte_carlo:                        # or latin_hypercube: {samples: N, variables: ...}
        draws: 200
        variables:
          J: {distribution: uniform, low: 0.8, high: 1.2, scales: [J_kgm2]}
          leakage: {distribution: loguniform, low: 0.3, high: 3.0, divides: [Rlkg_Nsm5, Ripl_Nsm5]}
          Psupl_Pa: {distribution: uniform, low: 8.0e6, high: 1.1e7}

A variable's value reaches the parameters by ``sets`` (the parameters take the value; default: the
parameter of the variable's own name), ``scales`` (the nominal value times it) or ``divides`` (the
nominal over it: a leakage factor on a leakage *resistance*). The distributions are those of
``hil_plant.campaign.distributions``. Relative paths are read from the spec's folder. Every error
names the spec, the key path and what is wrong, with the closest known key or name:
``error: c.yaml: axes.monte_carlo.variables.J.distribution: 'unifrom' is not one of ...``.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hil_plant.campaign.distributions import Distribution, parse_distribution
from hil_plant.errors import ConfigError
from hil_plant.suggest import hint
from hil_plant.yaml_io import Section, as_number, load_yaml

__all__ = ["PRODUCE_KINDS", "CampaignSpec", "Target", "Variable", "load_spec", "parse_spec"]

PRODUCE_KINDS = ("acceptance", "simulate", "diagnose")
TOP_LEVEL_KEYS = frozenset({"name", "description", "seed", "config", "produce", "axes", *PRODUCE_KINDS})
AXES = frozenset(
    {"plans", "scenarios", "logs", "controllers", "faults", "grid", "monte_carlo", "latin_hypercube"}
)
#: the axis of inputs each kind of point reads (the other kinds' axes make no sense on it)
KIND_AXIS = {"acceptance": "plans", "simulate": "scenarios", "diagnose": "logs"}
PRODUCE_KEYS = {
    "acceptance": frozenset({"plan", "controller", "plots"}),
    "simulate": frozenset({"scenario", "duration_s", "readings"}),
    "diagnose": frozenset({"measured", "held_out_fraction"}),
}
TARGET_MODES = ("sets", "scales", "divides")
GRID_KEYS = frozenset({"values", "from", "to", "count", "spacing"})
MAX_POINTS = 1_000_000


@dataclass(frozen=True)
class Target:
    """How a variable's value reaches the parameters: ``mode`` on each of ``params``."""

    mode: str  # one of TARGET_MODES
    params: tuple[str, ...]

    def apply(self, value: float, current: dict[str, float]) -> None:
        for name in self.params:
            if self.mode == "sets":
                current[name] = value
            elif self.mode == "scales":
                current[name] = current[name] * value
            else:
                current[name] = current[name] / value


@dataclass(frozen=True)
class Variable:
    """One varied quantity: a grid's values or a design's distribution, and where it goes."""

    name: str
    path: str  # key path in the spec, for errors
    target: Target
    values: tuple[float, ...] = ()  # a grid variable
    distribution: Distribution | None = None  # a drawn variable


@dataclass(frozen=True)
class CampaignSpec:
    """A loaded, checked campaign spec (module docstring). Paths are resolved."""

    path: str
    name: str
    description: str
    seed: int
    produce: str
    config: str | None  # resolved config path; None: each plan's own
    cases: tuple[tuple[str, ...], ...]  # the kind's input axis: plans, scenarios ((): none) or log sets
    controllers: tuple[str, ...]
    faults: tuple[str | None, ...]
    grid: tuple[Variable, ...]
    design: str | None  # "monte_carlo", "latin_hypercube" or None
    samples: int
    drawn: tuple[Variable, ...]
    plots: bool = True
    duration_s: float | None = None
    readings: tuple[str, ...] = ()
    held_out_fraction: float = 0.4
    digest: str = ""

    @property
    def variables(self) -> tuple[Variable, ...]:
        return (*self.grid, *self.drawn)


def _file(section: Section, key: str, value: Any, base: Path) -> str:
    """A file named in the spec, from the spec's folder; it must exist."""
    if not isinstance(value, str) or not value.strip():
        raise section.error(key, f"must be a file name, got {value!r}")
    path = Path(value)
    if not path.is_absolute():
        path = base / path
    if not path.is_file():
        raise section.error(key, f"no such file: {value}")
    return str(path)


def _config(root: Section, base: Path) -> str | None:
    from hil_plant.config import resolve_config
    from hil_plant.rigs import rig_names

    if "config" not in root.data:
        return None
    text = root.string("config")
    if text in rig_names():
        try:
            return str(resolve_config(text))
        except ConfigError as err:
            raise root.error("config", err.what) from None
    if not Path(text).suffix and len(Path(text).parts) == 1 and not (base / text).exists():
        raise root.error("config", f"unknown rig {text!r} ({hint(text, rig_names(), 'rigs')})")
    return _file(root, "config", text, base)


def _list(section: Section, key: str) -> list[Any]:
    value = section.data[key]
    if not isinstance(value, list):
        raise section.error(key, f"must be a list, got {value!r}")
    if not value:
        raise section.error(key, "must not be empty")
    return value


def _controller(section: Section, key: str, value: Any) -> str:
    from hil_plant.acceptance.session import load_controller

    if not isinstance(value, str):
        raise section.error(key, f"must be a controller (module:object or reference), got {value!r}")
    try:
        load_controller(value)
    except ConfigError as err:
        raise section.error(key, err.what) from None
    return value


def _target(section: Section, name: str) -> Target:
    given = [mode for mode in TARGET_MODES if mode in section.data]
    if len(given) > 1:
        raise section.error(given[1], f"give one of {', '.join(TARGET_MODES)}, not {' and '.join(given)}")
    mode = given[0] if given else "sets"
    raw = section.data.get(mode, name)
    names = [raw] if isinstance(raw, str) else raw
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise section.error(mode, f"must be a parameter name or a list of them, got {raw!r}")
    return Target(mode, tuple(names))


def _grid_values(section: Section) -> tuple[float, ...]:
    if "values" in section.data:
        for key in ("from", "to", "count", "spacing"):
            if key in section.data:
                raise section.error(key, "give values, or from/to/count, not both")
        raw = section.data["values"]
        if not isinstance(raw, list):
            raise section.error("values", f"must be a list of numbers, got {raw!r}")
        if not raw:
            raise section.error("values", "empty range: give at least one value")
        return tuple(as_number(v, section.error, f"values[{i}]") for i, v in enumerate(raw))
    start = section.number("from")
    stop = section.number("to")
    count = section.integer("count", low=1, high=100_000)
    spacing = section.string("spacing", "linear", choices=("linear", "log"))
    if count > 1 and start == stop:
        raise section.error("to", f"empty range: from and to are both {start:g}")
    if spacing == "log":
        if start <= 0.0 or stop <= 0.0:
            raise section.error("from", "a log spacing needs from and to above 0")
        return tuple(float(v) for v in np.geomspace(start, stop, count))
    return tuple(float(v) for v in np.linspace(start, stop, count))


def _variables(section: Section, drawn: bool) -> tuple[Variable, ...]:
    if not section.data:
        raise section.error("", "empty: give at least one variable")
    found = []
    for name in section.data:
        if not isinstance(name, str):
            raise section.error(str(name), "variable names must be strings")
        item = section.section(name)
        target = _target(item, name)
        extra = frozenset(TARGET_MODES)
        if drawn:
            if "values" in item.data or "from" in item.data:
                raise item.error("distribution", "a drawn variable takes a distribution, not values")
            distribution = parse_distribution(item, extra)
            found.append(Variable(name, item.path, target, distribution=distribution))
        else:
            item.check_keys(GRID_KEYS | extra)
            found.append(Variable(name, item.path, target, values=_grid_values(item)))
    return tuple(found)


def _design(axes: Section) -> tuple[str | None, int, tuple[Variable, ...]]:
    designs = [d for d in ("monte_carlo", "latin_hypercube") if d in axes.data]
    if len(designs) > 1:
        raise axes.error("latin_hypercube", "give monte_carlo or latin_hypercube, not both")
    if not designs:
        return None, 1, ()
    design = designs[0]
    section = axes.section(design)
    count_key = "draws" if design == "monte_carlo" else "samples"
    section.check_keys(frozenset({count_key, "variables"}), required=frozenset({count_key, "variables"}))
    samples = section.integer(count_key, low=1, high=MAX_POINTS)
    return design, samples, _variables(section.section("variables"), drawn=True)


def _cases(
    spec_kind: str, root: Section, axes: Section, produce: Section, base: Path
) -> list[tuple[str, ...]]:
    """The input axis of the kind: plans, scenarios or sets of logs."""
    axis = KIND_AXIS[spec_kind]
    for other in set(KIND_AXIS.values()) - {axis}:
        if other in axes.data:
            raise axes.error(other, f"a {spec_kind} campaign has no {other} axis (it takes {axis})")
    single = {"plans": "plan", "scenarios": "scenario", "logs": "measured"}[axis]
    if axis in axes.data:
        if single in produce.data:
            raise produce.error(single, f"given as the axis {axes.path}.{axis} too: give one")
        values = _list(axes, axis)
        cases = []
        for i, value in enumerate(values):
            if axis == "logs":
                files = value if isinstance(value, list) else [value]
                if not files:
                    raise axes.error(f"{axis}[{i}]", "must not be empty")
                cases.append(tuple(_file(axes, f"{axis}[{i}]", f, base) for f in files))
            elif value is None and axis == "scenarios":
                cases.append(())
            else:
                cases.append((_file(axes, f"{axis}[{i}]", value, base),))
        return cases
    if single not in produce.data:
        if axis == "scenarios":
            return [()]
        raise produce.error(single, f"missing: name it here, or give the axis axes.{axis}")
    if axis == "logs":
        files = _list(produce, single)
        return [tuple(_file(produce, f"{single}[{i}]", f, base) for i, f in enumerate(files))]
    return [(_file(produce, single, produce.data[single], base),)]


def _digest(data: Any, files: list[str]) -> str:
    """The spec's identity: its data and the content of every file it names, so that a folder of
    results is never continued from another spec (or a changed plan)."""
    sha = hashlib.sha256(json.dumps(data, sort_keys=True, default=str).encode())
    for name in sorted(set(files)):
        sha.update(name.encode())
        sha.update(Path(name).read_bytes())
    return sha.hexdigest()


def parse_spec(data: Any, file: str, base: Path | None = None) -> CampaignSpec:
    """A checked campaign spec from YAML data; ``file`` names it in errors."""
    base = base if base is not None else Path(file).resolve().parent
    root = Section(data, file)
    root.check_keys(TOP_LEVEL_KEYS, required=frozenset({"produce"}))
    kind = root.string("produce", choices=PRODUCE_KINDS)
    for other in set(PRODUCE_KINDS) - {kind}:
        if other in root.data:
            raise root.error(other, f"a section for produce: {other}, but this campaign produces {kind}")
    name = root.string("name", Path(file).stem)
    description = root.string("description", "")
    seed = root.integer("seed", 0, low=0, high=2**63 - 1)
    config = _config(root, base)
    if config is None and kind != "acceptance":
        raise root.error("config", f"missing: a {kind} campaign needs the rig's config (or its name)")
    produce = root.section(kind)
    produce.check_keys(PRODUCE_KEYS[kind])
    axes = root.section("axes")
    axes.check_keys(AXES)
    cases = _cases(kind, root, axes, produce, base)
    if "controllers" in axes.data:
        if kind != "acceptance":
            raise axes.error("controllers", f"a {kind} campaign runs no controller")
        if "controller" in produce.data:
            raise produce.error("controller", f"given as the axis {axes.path}.controllers too: give one")
        controllers = tuple(
            _controller(axes, f"controllers[{i}]", c) for i, c in enumerate(_list(axes, "controllers"))
        )
    elif kind == "acceptance":
        controllers = (_controller(produce, "controller", produce.data.get("controller", "reference")),)
    else:
        controllers = ("",)
    if "faults" in axes.data:
        if kind == "diagnose":
            raise axes.error("faults", "a diagnosis reads logs: it injects no faults")
        faults = tuple(
            None if f is None else _file(axes, f"faults[{i}]", f, base)
            for i, f in enumerate(_list(axes, "faults"))
        )
    else:
        faults = (None,)
    grid = _variables(axes.section("grid"), drawn=False) if "grid" in axes.data else ()
    design, samples, drawn = _design(axes)
    names = [v.name for v in (*grid, *drawn)]
    for v in (*grid, *drawn):
        if names.count(v.name) > 1:
            raise ConfigError(file, f"{v.path}: the variable {v.name!r} is given twice")
    plots = True
    duration_s = None
    readings: tuple[str, ...] = ()
    held_out_fraction = 0.4
    if kind == "acceptance" and "plots" in produce.data:
        plots = produce.data["plots"]
        if not isinstance(plots, bool):
            raise produce.error("plots", f"must be true or false, got {plots!r}")
    if kind == "simulate":
        if "duration_s" in produce.data:
            duration_s = produce.number("duration_s", low=0.0, high=1.0e5, low_inclusive=False)
        raw = produce.data.get("readings", [])
        if not isinstance(raw, list) or not all(isinstance(r, str) for r in raw):
            raise produce.error("readings", f"must be a list of reading names, got {raw!r}")
        readings = tuple(raw)
    if kind == "diagnose":
        held_out_fraction = produce.number("held_out_fraction", 0.4, low=0.05, high=0.8)
    files = [f for case in cases for f in case] + [f for f in faults if f] + ([config] if config else [])
    spec = CampaignSpec(
        file, name, description, seed, kind, config, tuple(cases), controllers, faults, grid, design,
        samples, drawn, plots, duration_s, readings, held_out_fraction, _digest(data, files),
    )  # fmt: skip
    total = len(cases) * len(controllers) * len(faults) * samples
    for v in grid:
        total *= len(v.values)
    if total > MAX_POINTS:
        raise root.error("axes", f"{total} points: more than {MAX_POINTS}")
    return spec


def load_spec(path: str | Path) -> CampaignSpec:
    """Read and check a campaign spec file (the points are checked by ``expand``)."""
    return parse_spec(load_yaml(path), str(path), Path(path).resolve().parent)
