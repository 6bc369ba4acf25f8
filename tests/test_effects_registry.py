"""The registry of effects (``hil_plant.effects``): the shipped modules in the gap library's order,
effects from other packages through the entry-point group ``hil_plant.effects``, the ids and
descriptions derived from it; and the bindings ``compose`` checks (a role a form reads that nothing
binds, a role an attachment declares that no form reads)."""

from __future__ import annotations

import dataclasses
import importlib
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hil_plant import effects
from hil_plant.effects.spec import Effect
from hil_plant.errors import ConfigError
from hil_plant.models.base import ModelParams, PlantModel
from hil_plant.models.compose import Attachment, CompositionError, Span, compose, param
from hil_plant.rigs.hst.equations import TEMPLATE as HST_TEMPLATE

ROOT = Path(__file__).resolve().parent.parent

#: the gap library's order before the registry derived it: the ranking keeps it
LIBRARY_ORDER = (
    "valve_dead_band",
    "friction_stiction",
    "load_valve_nonlinear",
    "piston_ripple",
    "bulk_modulus",
    "line_dynamics",
    "valve_dynamics",
    "sensor_delay",
    "sensor_bias_gain",
    "supply_pressure_droop",
    "leakage_change",
    "drive_current_noise",
    "load_friction",
    "cross_port_relief",
)


@pytest.fixture
def fresh_registry() -> Iterator[None]:
    effects.refresh()
    yield
    effects.refresh()


def _fake_distribution(root: Path, name: str, entry_points: str, module_source: str) -> None:
    """A distribution as pip would leave it: a module and its .dist-info with entry_points.txt."""
    (root / f"{name}.py").write_text(module_source)
    info = root / f"{name}-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[hil_plant.effects]\n{entry_points}\n")


def test_the_shipped_effects_keep_the_library_order_and_describe_themselves() -> None:
    from hil_plant.gap.effects import DESCRIPTIONS, EFFECT_IDS, OUTPUT_EFFECTS, describe

    assert effects.shipped_ids() == LIBRARY_ORDER
    assert EFFECT_IDS[: len(LIBRARY_ORDER)] == LIBRARY_ORDER
    assert {"sensor_delay", "sensor_bias_gain"} == OUTPUT_EFFECTS
    for effect_id in LIBRARY_ORDER:
        effect = effects.get_effect(effect_id)
        assert effect.id == effect_id and DESCRIPTIONS[effect_id] == effect.description
        assert describe(effect_id) == effect.description and len(effect.description) > 20
    assert describe("no_such_effect") == "no_such_effect"


def test_an_unknown_effect_names_the_known_ones() -> None:
    with pytest.raises(
        ConfigError, match="unknown effect 'valve_lap'; known: valve_dead_band, friction_stiction"
    ):
        effects.get_effect("valve_lap")


def test_an_effect_from_another_package_registers_through_the_entry_point(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, fresh_registry: None
) -> None:
    source = (
        "from hil_plant.effects.spec import Effect\n"
        "EFFECT = Effect(id='seal_wear', description='a worn seal: more friction')\n"
        "SHADOW = Effect(id='bulk_modulus', description='not the shipped one')\n"
        "WRONG = Effect(id='another', description='declares another id')\n"
    )
    entries = "seal_wear = wear_pkg:EFFECT\nbulk_modulus = wear_pkg:SHADOW\nmisnamed = wear_pkg:WRONG"
    _fake_distribution(tmp_path, "wear_pkg", entries, source)
    monkeypatch.syspath_prepend(str(tmp_path))
    effects.refresh()
    found, shadowed = effects.effect_entries()
    # shipped first in their order, then the registered ones by id
    assert [e.name for e in found] == [*LIBRARY_ORDER, "misnamed", "seal_wear"]
    assert effects.get_effect("seal_wear").description == "a worn seal: more friction"
    assert found[-1].origin == "wear_pkg"
    # a shipped id is not taken over: the package's entry is reported as shadowed
    assert effects.get_effect("bulk_modulus").description.startswith("air in the oil")
    assert [(e.name, e.origin, e.shadowed_by) for e in shadowed] == [
        ("bulk_modulus", "wear_pkg", "hil_plant")
    ]
    with pytest.raises(ConfigError, match="wear_pkg:WRONG declares the id 'another'"):
        effects.get_effect("misnamed")
    sys.modules.pop("wear_pkg", None)


def test_a_broken_entry_point_is_a_clear_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, fresh_registry: None
) -> None:
    _fake_distribution(tmp_path, "broken_effect", "broken = broken_effect:EFFECT", "EFFECT = 42\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    effects.refresh()
    with pytest.raises(
        ConfigError, match=r"broken_effect:EFFECT is a int, not a hil_plant.effects.spec.Effect"
    ):
        effects.get_effect("broken")
    sys.modules.pop("broken_effect", None)


def _placeholders(module: object) -> set[str]:
    """The integer placeholders the module's forms read (``STIC_EXCESS = 0``)."""
    found: set[str] = set()
    for value in vars(module).values():
        code = getattr(value, "__code__", None)
        if code is None or getattr(value, "__module__", None) != getattr(module, "__name__", None):
            continue
        found |= {n for n in code.co_names if n.isupper() and type(vars(module).get(n)) is int}
    return found


@pytest.mark.parametrize("effect_id", [e for e in LIBRARY_ORDER if not e.startswith("sensor_")])
def test_each_effect_declares_every_role_its_forms_read(effect_id: str) -> None:
    module = importlib.import_module(f"hil_plant.effects.{effect_id}")
    declared = set(module.EFFECT.roles)
    assert _placeholders(module) <= declared
    assert declared <= _placeholders(module) | {"CLOCK"}  # no role declared that no form reads


def _dead_band(**changes: Any) -> Attachment:
    from hil_plant.effects import valve_dead_band

    width = Span(null=0.0, low=0.0, high=15.0, probes=(1.0,))
    return dataclasses.replace(valve_dead_band.attach(width=width, unit="mA", suffix="mA"), **changes)


def test_a_misspelt_role_is_refused_with_the_role_the_effect_and_the_rig() -> None:
    misspelt = param(role="DB_WIDHT", name="gap_dead_band_mA", unit="mA", span=Span(null=0, low=0, high=15))
    with pytest.raises(
        CompositionError, match=r"rig hst: effect valve_dead_band declares the role 'DB_WIDHT'"
    ):
        compose(HST_TEMPLATE, (_dead_band(params=(misspelt,)),))
    # without its declared roles the form's placeholders are the roles: its own (DB_EXPONENT,
    # DB_SKEW, DB_WIDTH; the first named) are bound to nothing
    with pytest.raises(
        CompositionError,
        match=r"effect valve_dead_band's form at site 'valve_opening' reads the role 'DB_EXPONENT'",
    ):
        compose(HST_TEMPLATE, (_dead_band(params=(misspelt,), roles=()),))
    # a form whose parameter is not declared at all
    with pytest.raises(
        CompositionError, match=r"reads the role 'DB_EXPONENT', which rig hst binds to nothing"
    ):
        compose(HST_TEMPLATE, (_dead_band(params=()),))
    assert isinstance(CompositionError("rig hst", "x"), ValueError | ConfigError)


def test_a_form_reading_a_rig_quantity_the_rig_does_not_bind_is_refused() -> None:
    from hil_plant.effects import leakage_change
    from hil_plant.rigs.mts_press.equations import TEMPLATE as PRESS

    # the press's equations have no site leakage, so no R_CROSS; a site it does have, carrying a
    # form that reads the hst's resistances (and its orifice transition), is refused for a role it
    # cannot bind
    worn = Span(null=1.0, low=0.0, high=10.0)
    law = Span(null=1.0, low=0.5, high=1.0)
    leak = leakage_change.attach(cross_factor=worn, external_factor=worn, exponent=law, reference_Pa=worn)
    moved = dataclasses.replace(leak, forms={"spool_lag": leak.forms["leakage"]})
    with pytest.raises(CompositionError, match=r"rig mts_press: .* reads the role '(DP_LAM|R_CROSS)'"):
        compose(PRESS, (moved,))


def test_the_example_rig_s_own_effect_at_null_is_the_bare_rig_and_on_opens_the_holding_valve(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """``rotary_rig.vane_leakage`` from the example's source (the fresh-venv test installs it)."""
    from hil_plant.solver.simulate import Solver, steady_state

    monkeypatch.syspath_prepend(str(ROOT / "examples" / "rotary_rig"))
    rotary_effects = importlib.import_module("rotary_rig.effects")
    equations = importlib.import_module("rotary_rig.equations")
    assert isinstance(importlib.import_module("rotary_rig.vane_leakage").EFFECT, Effect)
    composed = rotary_effects.attach(("vane_leakage",)).model
    n = 400
    u = np.full((n, 1), 2.0)  # the spool a little open: chamber A pressurised against the spring

    def run(model: PlantModel, params: ModelParams) -> np.ndarray:
        x0 = steady_state(model, params, u[0], frame_s=1e-3, substeps=2)
        states, readings, done = Solver(model, params, 1e-3, 2).run(x0, u)
        assert done == n
        return np.hstack([readings, states])

    bare = run(equations.ROTARY, equations.RotaryParams())
    null = composed.params_type(**vars(equations.RotaryParams()))
    np.testing.assert_array_equal(run(composed, null), bare)
    worn = dataclasses.replace(null, gap_vane_gap_growth_1_Pa=5e-8)
    moved = run(composed, worn)
    # the open spool holds the shaft where the spring balances the chambers' difference: a vane
    # that leaks more with that difference holds a smaller one, so a smaller angle
    angle = equations.ROTARY.output_names.index("angle_deg")
    assert moved[-1, angle] < bare[-1, angle] - 0.5
    for name in ("rotary_rig", "rotary_rig.effects", "rotary_rig.equations", "rotary_rig.vane_leakage"):
        sys.modules.pop(name, None)
