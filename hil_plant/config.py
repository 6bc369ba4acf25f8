"""Plant configs: which plant, its parameters, the solver settings and the bus section.

A config file (YAML)::

    plant: hst                      # a rig of hil_plant.rigs (``hil-plant rigs`` lists them)
    params: {J_kgm2: 0.014, ...}    # overrides of the plant's parameter dataclass, SI units in names
    solver: {frame_s: 0.001, substeps: 3, jacobian: per_substep}
    initial: {valve_current_mA: 3.0, load_resistance_Nsm5: 5.0e9}   # inputs before the first frame
    bus: {...}                      # the DBC signal map, read by hil_plant.bus (only by `run`);
                                    # its key names are checked here for every command

Every error names the file and the key path: ``error: configs/x.yaml: params.J_kgm2: must be finite``.
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hil_plant.errors import ConfigError
from hil_plant.models.base import ModelParams, PlantModel
from hil_plant.rigs import get_rig, rig_names
from hil_plant.rigs.spec import Rig
from hil_plant.shipped import shipped_dir
from hil_plant.suggest import closest, hint
from hil_plant.yaml_io import Section, as_number, load_yaml

TOP_LEVEL_KEYS = frozenset({"plant", "base", "description", "params", "solver", "initial", "effects", "bus"})
#: the sections a config's ``base`` contributes key by key (its own keys override the base's)
MERGED_SECTIONS = ("params", "solver", "initial", "bus")
#: The keys of the ``bus`` section. hil_plant.runtime.settings reads their values (it needs the bus
#: layer and the DBC); their names are checked here, at load, so that every command that reads a
#: config (``simulate`` too, which never opens a bus) rejects a misspelt one the same way.
BUS_SECTION_KEYS = frozenset(
    {
        "interface",
        "channel",
        "bitrate",
        "options",
        "rx_timeout_cycles",
        "safe_values",
        "dbc",
        "signals",
        "on_loss",
        "loss_timeout_s",
        "reconnect",
        "rx_filter",
    }
)
BUS_RECONNECT_KEYS = frozenset({"initial_backoff_s", "factor", "max_backoff_s", "max_attempts"})
SOLVER_KEYS = frozenset({"frame_s", "substeps", "jacobian"})


@dataclass(frozen=True)
class SolverSettings:
    frame_s: float = 1.0e-3
    substeps: int = 3
    # "per_substep" (default) re-linearises at every sub-step; "per_frame" once a frame (cheaper)
    refresh_jacobian: bool = True


@dataclass(frozen=True)
class PlantConfig:
    """A loaded, validated plant config."""

    path: str
    rig: Rig
    params: ModelParams
    solver: SolverSettings
    initial_inputs: dict[str, float]
    bus: dict[str, Any] = field(default_factory=dict)
    description: str = ""
    # effects attached to the rig's equations (``Rig.effects``), by id; their parameters are fields
    # of ``params`` at their null values until a fault or the plan moves them
    effects: tuple[str, ...] = ()

    @property
    def model(self) -> PlantModel:
        """The rig's model, composed with the attached effects when there are any."""
        if not self.effects:
            return self.rig.model
        return rig_effects(self.rig, self.path).attach(self.effects).model

    def with_effects(self, effect_ids: Sequence[str], where: str) -> PlantConfig:
        """A copy with ``effect_ids`` attached too (a fault script's or a plan's); ``where`` names
        the source in errors."""
        wanted = tuple(dict.fromkeys((*self.effects, *effect_ids)))
        if wanted == self.effects:
            return self
        module = rig_effects(self.rig, where)
        carried = [a.effect_id for a in module.ATTACHMENTS]
        self.check_effects(wanted, where)
        ordered = tuple(e for e in carried if e in wanted)
        composed = module.attach(ordered).model
        params = composed.params_type(**vars(self.params))
        return dataclasses.replace(self, effects=ordered, params=params)

    def check_effects(self, effect_ids: Sequence[str], where: str) -> None:
        """A ConfigError at ``where`` for the first of ``effect_ids`` the rig does not carry, with
        the closest it does (``valve_dynamic``: did you mean `valve_dynamics`?) or its list."""
        if not effect_ids:
            return
        carried = [a.effect_id for a in rig_effects(self.rig, where).ATTACHMENTS]
        for effect_id in effect_ids:
            if effect_id not in carried:
                said = hint(effect_id, carried, "it carries")
                raise ConfigError(where, f"rig {self.rig.name} carries no effect {effect_id!r} ({said})")

    def with_params(self, overrides: dict[str, Any], where: str) -> PlantConfig:
        """A copy with parameters replaced; ``where`` names the source in errors."""
        return dataclasses.replace(
            self, params=build_params(self.model, overrides, where, "params", self.params)
        )


def rig_effects(rig: Rig, where: str) -> Any:
    """The module of the effects ``rig`` carries (``Rig.effects``); a ConfigError when it has none."""
    if rig.effects is None:
        raise ConfigError(where, f"rig {rig.name} carries no effects that can be attached at run time")
    return importlib.import_module(rig.effects)


def _parse_param_value(current: Any, value: Any, error: Any, key: str) -> Any:
    if isinstance(current, bool):
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in {"true", "false", "1", "0", "on", "off", "yes", "no"}:
            return value.lower() in {"true", "1", "on", "yes"}
        raise error(key, f"must be true or false, got {value!r}")
    return as_number(value, error, key)


def build_params(
    model: PlantModel,
    overrides: dict[str, Any],
    file: str,
    path: str = "params",
    base: ModelParams | None = None,
) -> ModelParams:
    """The plant's parameters with overrides applied and checked against physical bounds."""
    section = Section(overrides, file, path)
    params = base if base is not None else model.params_type()
    names = set(model.params_type.field_names())
    section.check_keys(names)
    changes = {
        key: _parse_param_value(getattr(params, key), value, section.error, key)
        for key, value in section.data.items()
    }
    params = dataclasses.replace(params, **changes)
    for name, what in params.problems():
        raise section.error(name, what)
    return params


def parse_inputs(model: PlantModel, data: Any, file: str, path: str) -> dict[str, float]:
    """Constant input values by canonical name, checked against the plant's input limits."""
    section = Section(data, file, path)
    section.check_keys(set(model.input_names))
    values: dict[str, float] = {}
    for name in model.input_names:
        if name in section.data:
            low, high = model.input_limits[model.input_names.index(name)]
            values[name] = section.number(name, low=low, high=high)
    return values


def _with_base(data: Any, file: str) -> Any:
    """A config's data on top of its ``base`` (a config file, relative to this one's folder): the
    base is read and checked as a config of its own first, so that its errors name it; then this
    file's ``params``, ``solver``, ``initial`` and ``bus`` override the base's key by key and its
    other keys replace the base's. A bench variant of a rig's config is its differences alone."""
    if not isinstance(data, dict) or "base" not in data:
        return data
    base = data["base"]
    if not isinstance(base, str) or not base:
        raise ConfigError(file, f"base: must be the path of a plant config, got {base!r}")
    base_path = Path(file).parent / base
    if base_path.resolve() == Path(file).resolve():
        raise ConfigError(file, "base: a config cannot be its own base")
    load_config(base_path)  # the base's own errors, in its own words
    merged = dict(_with_base(load_yaml(base_path), str(base_path)))
    for key, value in data.items():
        if key == "base":
            continue
        if key in MERGED_SECTIONS and isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = {**merged[key], **value}
        else:
            merged[key] = value
    return merged


def _attach_config_effects(config: PlantConfig, root: Section) -> PlantConfig:
    """The rig elements and effects the config's ``effects`` section switches on, each with its
    parameters: ``{cross_port_relief: {gap_port_relief_crack_Pa: 1.2e7, ...}}``."""
    raw = root.data.get("effects")
    if raw is None:
        return config
    if not isinstance(raw, dict):
        raise root.error("effects", f"must be a mapping of effect id -> its parameters, got {raw!r}")
    where = f"{config.path}: effects"
    config = config.with_effects(list(raw), where)
    for effect_id, values in raw.items():
        section = root.section("effects").section(effect_id)
        declared = next(a for a in rig_effects(config.rig, where).ATTACHMENTS if a.effect_id == effect_id)
        section.check_keys({p.name for p in declared.params})
        if values:
            params = build_params(
                config.model, dict(values), config.path, f"effects.{effect_id}", config.params
            )
            config = dataclasses.replace(config, params=params)
    return config


def load_config(path: str | Path) -> PlantConfig:
    """Read and validate a plant config file."""
    file = str(path)
    root = Section(_with_base(load_yaml(path), file), file)
    root.check_keys(TOP_LEVEL_KEYS, required={"plant"})
    plant_name = root.string("plant", choices=rig_names())
    try:
        rig = get_rig(plant_name)
    except ConfigError as err:
        raise root.error("plant", err.what) from None
    model = rig.model
    params = build_params(model, root.data.get("params") or {}, file)
    solver_section = root.section("solver")
    solver_section.check_keys(SOLVER_KEYS)
    solver = SolverSettings(
        frame_s=solver_section.number("frame_s", 1.0e-3, low=1.0e-5, high=0.1),
        substeps=solver_section.integer("substeps", rig.substeps, low=1, high=1000),
        refresh_jacobian=solver_section.string(
            "jacobian", "per_substep", choices=("per_substep", "per_frame")
        )
        == "per_substep",
    )
    initial = parse_inputs(model, root.data.get("initial"), file, "initial")
    bus = root.data.get("bus") or {}
    if not isinstance(bus, dict):
        raise root.error("bus", "must be a mapping")
    bus_section = root.section("bus")
    bus_section.check_keys(BUS_SECTION_KEYS)
    if isinstance(bus.get("reconnect"), dict):
        bus_section.section("reconnect").check_keys(BUS_RECONNECT_KEYS)
    description = root.data.get("description", "")
    if not isinstance(description, str):
        raise root.error("description", "must be a string")
    return _attach_config_effects(PlantConfig(file, rig, params, solver, initial, bus, description), root)


def config_dir() -> Path:
    """The shipped configs/ folder: the source tree's, else the installed one (hil_plant.shipped)."""
    return shipped_dir("configs")


def resolve_config(name_or_path: str) -> Path:
    """A config path; a bare rig name ('hst', 'cylinder', a registered rig) means its default config.

    A path (with a folder part or an extension) is taken as given, unlooked at. A bare word that is
    neither a rig name nor a file is a rig name misspelt: the error lists the shipped configs and
    the closest of them (``hil-plant run hts``: did you mean `hst`?).
    """
    if name_or_path in rig_names():
        rig = get_rig(name_or_path)
        path = Path(rig.config)
        return path if path.is_absolute() else config_dir() / path
    path = Path(name_or_path)
    if path.suffix or len(path.parts) != 1 or path.exists():
        return path
    raise ConfigError(name_or_path, f"no such file, nor a shipped config ({_shipped_hint(name_or_path)})")


def resolve_shipped_file(name_or_path: str, folder: str, what: str) -> Path:
    """A file path; a bare name is the shipped file of that stem in ``configs/<folder>``
    (``hil-plant accept hst_speed`` is ``configs/acceptance/hst_speed.yaml``), as a bare rig name is
    its config (``resolve_config``). A path is taken as given (its reader says when it is missing,
    with the closest file beside it); a bare name that is neither a file nor shipped is a
    ConfigError with the closest shipped name and the list."""
    path = Path(name_or_path)
    if path.suffix or len(path.parts) != 1 or path.exists():
        return path
    try:
        shipped = {p.stem: p for p in sorted((config_dir() / folder).glob("*.yaml"))}
    except ConfigError:
        shipped = {}  # an installation without its configs: only paths work
    if name_or_path in shipped:
        return shipped[name_or_path]
    match = closest(name_or_path, shipped)
    said = f"did you mean `{match}`? " if match is not None else ""
    listed = ", ".join(shipped) or "none"
    raise ConfigError(name_or_path, f"no such file, nor a shipped {what} ({said}shipped: {listed})")


def _shipped_hint(name: str) -> str:
    """``did you mean `hst`? shipped: hst, cylinder, ..., or a file of <configs>: a.yaml, ...``"""
    try:
        folder: Path | None = config_dir()
    except ConfigError:
        folder = None  # an installation without its configs: the names are all there is
    files = {p.name: p for p in sorted(folder.glob("*.yaml"))} if folder is not None else {}
    names = rig_names()
    candidates: dict[str, str] = {rig: rig for rig in names}
    candidates.update({key: str(p) for p in files.values() for key in (p.name, p.stem)})
    match = closest(name, candidates)
    said = f"did you mean `{candidates[match]}`? " if match is not None else ""
    listed = ", ".join(names)
    if files:
        listed += f", or a file of {folder}: {', '.join(files)}"
    return f"{said}shipped: {listed}"


def default_config_path() -> Path:
    return resolve_config("hst")


def ensure_plant_input(model: PlantModel, name: str, file: str, path: str) -> int:
    if name not in model.input_names:
        raise ConfigError(
            file,
            f"{path}: {name!r} is not an input of plant {model.name} "
            f"(inputs: {', '.join(model.input_names)})",
        )
    return model.input_names.index(name)
