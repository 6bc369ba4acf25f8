"""The cross-port reliefs of a bench's hydrostatic motor (``hil_plant.effects.cross_port_relief``):
a rig element a plant config switches on (``effects:``, on a ``base`` config), never a suspect of
the diagnosis; closed, they are the paper's motor bit for bit, and a braking motor's outlet stops at
their setting plus the override its flow needs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hil_plant.cli import main
from hil_plant.config import config_dir, load_config
from hil_plant.effects.cross_port_relief import relief_flow
from hil_plant.errors import ConfigError
from hil_plant.gap.plants import gap_plant
from hil_plant.solver.simulate import simulate

CRACK_PA = 1.2e7
GAIN = 1.68e-10


def test_the_relief_passes_nothing_below_its_setting_and_the_excess_times_its_gain_above() -> None:
    assert relief_flow(1.19e7, CRACK_PA, GAIN) == 0.0
    assert relief_flow(-1.19e7, CRACK_PA, GAIN) == 0.0
    assert relief_flow(1.3e7, CRACK_PA, GAIN) == pytest.approx(GAIN * 1.0e6)
    assert relief_flow(-1.3e7, CRACK_PA, GAIN) == pytest.approx(-GAIN * 1.0e6)  # from B to A
    assert relief_flow(5.0e7, CRACK_PA, 0.0) == 0.0  # no gain: the paper's motor


def _braked(path: Path) -> tuple[np.ndarray, list[str]]:
    """Full speed at 8 mA, then the valve reversed at 0.6 s: the load's inertia drives the motor
    against its closing outlet."""
    config = load_config(path)
    n = 1500
    t = np.arange(n) * config.solver.frame_s
    u = np.tile(np.asarray(config.model.input_defaults, dtype=np.float64), (n, 1))
    u[:, 0] = np.where(t < 0.6, 8.0, -8.0)
    u[:, 1] = 5.0e9
    header, rows = simulate(
        config.model, config.params, u, frame_s=config.solver.frame_s, substeps=config.solver.substeps
    ).table()
    return np.asarray(rows), list(header)


def test_a_braking_motor_outlet_stops_at_the_setting_plus_the_override_of_its_flow() -> None:
    paper, header = _braked(config_dir() / "hst_dasgupta2006.yaml")
    bench, bench_header = _braked(config_dir() / "hst_bench.yaml")
    assert bench_header[: len(header)] == header
    outlet = header.index("p_motor_out_bar")
    speed = header.index("speed_rad_s")
    # driven, the ports stay below the 100 bar supply: the reliefs are shut and change nothing
    np.testing.assert_array_equal(bench[:590, : len(header)], paper[:590])
    # braked: the paper's motor pumps its outlet far past the setting, the bench's stops at it
    # plus the override the motor's whole flow needs (Dm w / K_r)
    override_bar = 1.68e-6 * float(np.max(paper[:, speed])) / GAIN / 1.0e5
    assert float(np.max(paper[:, outlet])) > 150.0
    assert CRACK_PA / 1.0e5 < float(np.max(bench[:, outlet])) <= CRACK_PA / 1.0e5 + override_bar


def test_the_bench_config_is_the_paper_config_with_the_reliefs_on() -> None:
    paper = load_config(config_dir() / "hst_dasgupta2006.yaml")
    bench = load_config(config_dir() / "hst_bench.yaml")
    assert paper.effects == () and bench.effects == ("cross_port_relief",)
    assert bench.params.gap_port_relief_crack_Pa == CRACK_PA  # type: ignore[attr-defined]
    assert bench.params.gap_port_relief_gain_m3_s_Pa == GAIN  # type: ignore[attr-defined]
    for name in paper.params.field_names():
        assert getattr(bench.params, name) == getattr(paper.params, name), name
    assert bench.solver == paper.solver and bench.initial_inputs == paper.initial_inputs


def test_a_rig_element_is_no_suspect_of_the_diagnosis() -> None:
    plant = gap_plant("hst")
    assert "cross_port_relief" not in plant.effects  # composed, never screened or fitted
    assert "gap_port_relief_crack_Pa" in plant.model.params_type.field_names()
    for rig in ("cylinder", "mts_press"):
        assert "cross_port_relief" not in gap_plant(rig).not_applicable


@pytest.mark.parametrize(
    ("text", "said"),
    [
        (
            "base: hst_dasgupta2006.yaml\neffects: {cross_port_relif: {}}\n",
            "effects: rig hst carries no effect 'cross_port_relif' (did you mean `cross_port_relief`?)",
        ),
        (
            "base: hst_dasgupta2006.yaml\neffects: {cross_port_relief: {gap_port_relief_crak_Pa: 1.0e+7}}\n",
            "effects.cross_port_relief.gap_port_relief_crak_Pa: unknown key (did you mean "
            "`gap_port_relief_crack_Pa`?)",
        ),
        (
            "base: hst_dasgupta2006.yaml\neffects: {cross_port_relief: {gap_port_relief_gain_m3_s_Pa: -1}}\n",
            "effects.cross_port_relief.gap_port_relief_gain_m3_s_Pa",
        ),
        ("base: no_such.yaml\n", "no_such.yaml: file not found"),
        ("base: [1]\nplant: hst\n", "base: must be the path of a plant config"),
        ("plant: hst\neffects: [cross_port_relief]\n", "effects: must be a mapping of effect id"),
    ],
)
def test_a_bad_effects_section_or_base_is_an_error_naming_its_key(
    text: str, said: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = tmp_path / "bench.yaml"
    (tmp_path / "hst_dasgupta2006.yaml").write_text((config_dir() / "hst_dasgupta2006.yaml").read_text())
    config.write_text(text)
    with pytest.raises(ConfigError) as caught:
        load_config(config)
    assert said in str(caught.value)
    assert main(["simulate", str(config), "--duration", "0.01", "--out", str(tmp_path / "x.csv")]) == 2
    assert said in capsys.readouterr().err
