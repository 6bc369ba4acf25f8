"""Plant configs for the diagnosis: the registry's plants through ``hil_plant.config``, and the plants
only the diagnosis simulates (``mts_press``) read here in the same format and with the same errors.

A config is the plant config of ``hil_plant.config`` (``plant``, ``description``, ``params``,
``solver``, ``initial``). ``mts_press`` is not in the real-time registry (it has no DBC and no bus
map: it models a rig that is measured, not emulated), so its config is parsed here::

    plant: mts_press
    params: {loop_gain_1_s: 46.5, ...}      # hil_plant.models.press_plant.PressParams
    solver: {frame_s: 0.001, substeps: 1}
"""

from __future__ import annotations

from dataclasses import dataclass

from hil_plant.config import build_params, load_config, parse_inputs, resolve_config
from hil_plant.errors import ConfigError
from hil_plant.models.base import ModelParams, PlantModel
from hil_plant.models.registry import PLANTS
from hil_plant.yaml_io import Section, load_yaml

DIAGNOSIS_ONLY = ("mts_press",)
TOP_LEVEL_KEYS = frozenset({"plant", "description", "params", "solver", "initial"})


@dataclass(frozen=True)
class DiagnosisConfig:
    """What the diagnosis takes from a plant config."""

    path: str
    plant: str
    model: PlantModel
    params: ModelParams
    substeps: int
    initial_inputs: dict[str, float]
    description: str


def _diagnosis_only_model(name: str) -> PlantModel:
    from hil_plant.models.press_plant import MTS_PRESS

    models = {"mts_press": MTS_PRESS}
    return models[name]


def load_diagnosis_config(name_or_path: str) -> DiagnosisConfig:
    """A plant config by path (or 'hst' / 'cylinder' for the shipped ones), checked."""
    path = resolve_config(name_or_path)
    data = load_yaml(path)
    file = str(path)
    root = Section(data, file)
    plant = root.data.get("plant") if isinstance(root.data, dict) else None
    if plant in PLANTS:
        config = load_config(path)
        return DiagnosisConfig(
            file,
            config.model.name,
            config.model,
            config.params,
            config.solver.substeps,
            config.initial_inputs,
            config.description,
        )
    root.check_keys(TOP_LEVEL_KEYS, required={"plant"})
    plant_name = root.string("plant", choices=tuple(sorted({*PLANTS, *DIAGNOSIS_ONLY})))
    model = _diagnosis_only_model(plant_name)
    params = build_params(model, root.data.get("params") or {}, file)
    solver = root.section("solver")
    solver.check_keys({"frame_s", "substeps", "jacobian"})
    substeps = solver.integer("substeps", 1, low=1, high=1000)
    initial = parse_inputs(model, root.data.get("initial"), file, "initial")
    description = root.data.get("description", "")
    if not isinstance(description, str):
        raise ConfigError(file, "description: must be a string")
    return DiagnosisConfig(file, plant_name, model, params, substeps, initial, description)
