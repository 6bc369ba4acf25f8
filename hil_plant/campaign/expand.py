"""A campaign's points: the product of its axes, each reproducible from the seed and its index.

The order is fixed: case (plan, scenario or logs) x controller x fault script x grid values
(the first variable slowest) x sample. Point ``k`` is the same point however many are run, so
``--limit N`` runs the first N and a resumed campaign the rest.

Draws. Monte Carlo sample ``s`` draws its variables (in the spec's order) from
``default_rng(SeedSequence(seed, spawn_key=(s,)))``: sample ``s`` of a campaign does not depend on
how many others there are, and every controller and fault script meets the same draws (common
random numbers: a difference between two controllers is theirs, not the draws'). A Latin hypercube
is a design of all its samples at once (one per stratum of every variable): it is drawn whole from
``SeedSequence(seed)``, then taken point by point the same way.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hil_plant.campaign.spec import CampaignSpec, Variable
from hil_plant.errors import ConfigError
from hil_plant.suggest import hint

if TYPE_CHECKING:
    from hil_plant.config import PlantConfig

__all__ = ["Point", "design_matrix", "expand", "point_id"]


@dataclass(frozen=True)
class Point:
    """One point of a campaign: what it runs (``case``, ``controller``, ``faults``, ``params``) and
    the values that show in its row (``inputs``)."""

    index: int
    point_id: str
    case: tuple[str, ...]
    controller: str
    faults: str | None
    params: dict[str, float] = field(default_factory=dict)
    inputs: dict[str, Any] = field(default_factory=dict)


def point_id(index: int) -> str:
    return f"p{index:05d}"


def design_matrix(spec: CampaignSpec) -> np.ndarray:
    """(samples, drawn variables) of the spec's design (module docstring); (1, 0) without one."""
    n_vars = len(spec.drawn)
    if spec.design is None:
        return np.zeros((1, 0))
    if spec.design == "monte_carlo":
        u = np.empty((spec.samples, n_vars))
        for s in range(spec.samples):
            u[s] = np.random.default_rng(np.random.SeedSequence(spec.seed, spawn_key=(s,))).random(n_vars)
    else:
        rng = np.random.default_rng(np.random.SeedSequence(spec.seed))
        n = spec.samples
        u = np.empty((n, n_vars))
        for j in range(n_vars):
            u[:, j] = (rng.permutation(n) + rng.random(n)) / n
    values = np.empty_like(u)
    for j, variable in enumerate(spec.drawn):
        assert variable.distribution is not None
        values[:, j] = variable.distribution.ppf(u[:, j])
    return values


def _label(path: str | None) -> str:
    return Path(path).name if path else "none"


def _case_label(spec: CampaignSpec, case: tuple[str, ...]) -> tuple[str, str]:
    key = {"acceptance": "plan", "simulate": "scenario", "diagnose": "logs"}[spec.produce]
    return key, "+".join(Path(f).name for f in case) if case else "none"


class _Configs:
    """The base config of each case, loaded once: its nominal parameters and its model."""

    def __init__(self, spec: CampaignSpec) -> None:
        self.spec = spec
        self._cache: dict[tuple[str, ...], PlantConfig] = {}

    def of(self, case: tuple[str, ...]) -> PlantConfig:
        if case not in self._cache:
            self._cache[case] = base_config(self.spec, case)
        return self._cache[case]


def base_config(spec: CampaignSpec, case: tuple[str, ...]) -> PlantConfig:
    """The config a case's points start from: the spec's, else (acceptance) its plan's."""
    from hil_plant.config import load_config

    if spec.config is not None:
        return load_config(spec.config)
    from hil_plant.acceptance.plan import load_plan

    return load_plan(case[0]).config


def _check_targets(spec: CampaignSpec, config: PlantConfig) -> None:
    names = set(config.model.params_type.field_names())
    for variable in spec.variables:
        for name in variable.target.params:
            if name not in names:
                raise ConfigError(
                    spec.path,
                    f"{variable.path}.{variable.target.mode}: {name!r} is not a parameter of rig "
                    f"{config.rig.name} ({hint(name, names, 'parameters')})",
                )
    if spec.produce == "simulate":
        outputs = config.model.output_names
        for i, reading in enumerate(spec.readings):
            if reading not in outputs:
                raise ConfigError(
                    spec.path,
                    f"simulate.readings[{i}]: {reading!r} is not a reading of rig {config.rig.name} "
                    f"({hint(reading, outputs, 'readings')})",
                )


def _params(variables: tuple[Variable, ...], values: tuple[float, ...], nominal: Any) -> dict[str, float]:
    current: dict[str, float] = {}
    for variable, value in zip(variables, values, strict=True):
        for name in variable.target.params:
            current.setdefault(name, float(getattr(nominal, name)))
        variable.target.apply(float(value), current)
    return current


def expand(spec: CampaignSpec, check: bool = True) -> list[Point]:
    """Every point of ``spec``, in order; with ``check`` each point's parameters are applied to its
    config first, so a draw outside a parameter's physical bounds is a spec error before any run."""
    configs = _Configs(spec)
    if check:
        for case in spec.cases:
            _check_targets(spec, configs.of(case))
    drawn = design_matrix(spec)
    grid_values = list(itertools.product(*(v.values for v in spec.grid)))
    variables = spec.variables
    points: list[Point] = []
    combos = itertools.product(spec.cases, spec.controllers, spec.faults, grid_values, range(drawn.shape[0]))
    for index, (case, controller, faults, grid, sample) in enumerate(combos):
        values = (*grid, *(float(x) for x in drawn[sample]))
        config = configs.of(case)
        params = _params(variables, values, config.params)
        case_key, case_label = _case_label(spec, case)
        inputs: dict[str, Any] = {case_key: case_label}
        if spec.produce == "acceptance":
            inputs["controller"] = controller
        if spec.produce != "diagnose":
            inputs["faults"] = _label(faults)
        if spec.design is not None:
            inputs["sample"] = sample
        inputs.update({v.name: float(x) for v, x in zip(variables, values, strict=True)})
        point = Point(index, point_id(index), case, controller, faults, params, inputs)
        if check and params:
            try:
                config.with_params(params, spec.path)
            except ConfigError as err:
                shown = ", ".join(f"{v.name} = {x:.6g}" for v, x in zip(variables, values, strict=True))
                raise ConfigError(spec.path, f"axes: point {point.point_id} ({shown}): {err.what}") from None
        points.append(point)
    return points
