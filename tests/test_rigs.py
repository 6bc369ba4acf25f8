"""The registry of rigs: the shipped ones, rigs from other packages through the entry-point group
``hil_plant.rigs``, and ``hil-plant rigs``."""

from __future__ import annotations

import importlib
import json
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from hil_plant import rigs
from hil_plant.cli import main
from hil_plant.errors import ConfigError
from hil_plant.rigs.spec import Rig

SHIPPED = ("cylinder", "hst", "mts_press")


@pytest.fixture
def fresh_registry() -> Iterator[None]:
    rigs.refresh()
    yield
    rigs.refresh()


def _fake_distribution(root: Path, name: str, entry_points: str, module_source: str) -> None:
    """A distribution as pip would leave it: a module and its .dist-info with entry_points.txt."""
    (root / f"{name}.py").write_text(module_source)
    info = root / f"{name}-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[hil_plant.rigs]\n{entry_points}\n")


def test_the_shipped_rigs_are_found_with_their_declarations() -> None:
    assert set(SHIPPED) <= set(rigs.rig_names())
    for name in SHIPPED:
        rig = rigs.get_rig(name)
        assert isinstance(rig, Rig)
        assert rig.name == name == rig.model.name
        assert rig.origin == "hil_plant"
        assert rig.substeps >= 1
        for fault_kind, targets in rig.fault_targets.items():
            names = {*rig.model.params_type.field_names(), *rig.model.input_names}
            assert set(targets) <= names, (name, fault_kind)
        for status in rig.status_fields:
            assert status.name in {*rig.model.output_names, *rig.model.input_names}


def test_an_unknown_rig_names_the_known_ones() -> None:
    with pytest.raises(ConfigError, match="unknown rig 'pump'; known: cylinder, hst"):
        rigs.get_rig("pump")


def test_a_rig_from_another_package_registers_through_the_entry_point(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, fresh_registry: None
) -> None:
    source = (
        "import dataclasses\n"
        "from hil_plant.rigs.hst import RIG as HST\n"
        "RIG = dataclasses.replace(HST, name='twin', model=dataclasses.replace(HST.model, name='twin'))\n"
        "SHADOW = HST\n"
    )
    _fake_distribution(tmp_path, "twin_rig", "twin = twin_rig:RIG\nhst = twin_rig:SHADOW", source)
    monkeypatch.syspath_prepend(str(tmp_path))
    rigs.refresh()
    assert "twin" in rigs.rig_names()
    twin = rigs.get_rig("twin")
    assert twin.origin == "twin_rig"
    # a shipped rig's name is not taken over: the package's entry is reported as shadowed
    assert rigs.get_rig("hst").origin == "hil_plant"
    _, shadowed = rigs.rig_entries()
    assert [(e.name, e.origin, e.shadowed_by) for e in shadowed] == [("hst", "twin_rig", "hil_plant")]


def test_a_broken_entry_point_is_a_clear_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, fresh_registry: None
) -> None:
    _fake_distribution(tmp_path, "broken_rig", "broken = broken_rig:RIG", "RIG = 42\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    rigs.refresh()
    with pytest.raises(ConfigError, match=r"broken_rig:RIG is a int, not a hil_plant.rigs.spec.Rig"):
        rigs.get_rig("broken")
    sys.modules.pop("broken_rig", None)


def test_rigs_command_lists_rigs_with_inputs_and_readings(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["rigs", "--json"]) == 0
    data = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    by_name = {rig["name"]: rig for rig in data["rigs"]}
    assert set(SHIPPED) <= set(by_name)
    assert by_name["hst"]["inputs"] == ["valve_current_mA", "load_resistance_Nsm5"]
    assert "position_mm" in by_name["cylinder"]["readings"]
    assert by_name["hst"]["effects"]["valve_dynamics"] == ["gap_spool_wn_ratio", "gap_spool_zeta_ratio"]
    assert set(by_name["mts_press"]["effects"]) == {"load_friction", "friction_stiction", "valve_dynamics"}
    assert by_name["mts_press"]["readings"] == ["position_mm", "force_N"]
    assert main(["rigs"]) == 0
    text = capsys.readouterr().out
    assert "hst  (hil_plant)" in text and "readings  spool_pos_mA" in text


def test_rigs_command_rejects_an_unknown_name(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["rigs", "hts"]) == 2
    assert "error: rigs: unknown rig 'hts'" in capsys.readouterr().err


def test_every_rig_simulates_from_its_shipped_config(tmp_path: Path) -> None:
    for name in SHIPPED:
        out = tmp_path / f"{name}.csv"
        assert main(["simulate", name, "--duration", "0.05", "--out", str(out)]) == 0
        header = out.read_text().splitlines()[0].split(",")
        assert header[0] == "time_s"
        assert set(rigs.get_rig(name).model.output_names) <= set(header)


def test_the_solver_cache_tag_follows_the_equations_of_a_rig_from_another_package(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # numba's disk cache of the frame step would otherwise keep an edited rig's old equations
    from hil_plant.solver.rosenbrock import _source_hash

    module = tmp_path / "tag_rig_equations.py"
    module.write_text("def derivative(x, u, p, dxdt):\n    dxdt[0] = -x[0]\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    derivative = importlib.import_module("tag_rig_equations").derivative

    before = _source_hash(derivative)
    assert _source_hash(derivative) == before
    module.write_text("def derivative(x, u, p, dxdt):\n    dxdt[0] = -2.0 * x[0]\n")
    assert _source_hash(derivative) != before
    sys.modules.pop("tag_rig_equations", None)


def test_the_solver_cache_tag_follows_the_effect_forms_beside_an_outside_rigs_equations(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # an outside rig's equations call forms in sibling modules; numba's cache must not outlive them
    from hil_plant.solver.rosenbrock import _source_hash

    package = tmp_path / "tag_rig_pkg"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "forms.py").write_text("def damping(x):\n    return x\n")
    (package / "equations.py").write_text(
        "from tag_rig_pkg.forms import damping\n\n"
        "def derivative(x, u, p, dxdt):\n    dxdt[0] = -damping(x[0])\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    derivative = importlib.import_module("tag_rig_pkg.equations").derivative

    before = _source_hash(derivative)
    (package / "forms.py").write_text("def damping(x):\n    return 3.0 * x\n")
    assert _source_hash(derivative) != before
    for name in ("tag_rig_pkg.equations", "tag_rig_pkg.forms", "tag_rig_pkg"):
        sys.modules.pop(name, None)
