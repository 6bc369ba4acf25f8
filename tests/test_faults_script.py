"""Fault scripts at load: defaults, every shipped example, and bad scripts failing with
``error: <file>: <entry>: <what>`` (exit 2 at the CLI, for ``run`` and ``simulate``)."""

from __future__ import annotations

import itertools
import os
import re
from pathlib import Path
from typing import Any

import pytest
from test_faults_support import plant_config

from hil_plant.cli import main
from hil_plant.errors import ConfigError
from hil_plant.faults import KINDS, FaultScript, get_kind, load_fault_script, parse_fault_script
from hil_plant.faults.base import FaultKind
from hil_plant.rigs import rig_names
from hil_plant.runtime.hooks import FrameHooks

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = sorted((ROOT / "configs" / "faults").glob("*.yaml"))
_channels = itertools.count()


def load(*entries: dict[str, Any], plant: str = "hst", **top: Any) -> FaultScript:
    return FaultScript.from_data({"faults": list(entries), **top}, plant_config(plant), "test.yaml")


def error_of(*entries: dict[str, Any], plant: str = "hst", **top: Any) -> str:
    with pytest.raises(ConfigError) as err:
        load(*entries, plant=plant, **top)
    return str(err.value)


STUCK = {"kind": "stuck", "target": "speed_rad_s", "at_s": 1.0}


def test_a_script_loads_with_defaults() -> None:
    script = load(STUCK, {"id": "second", "kind": "stuck", "target": "speed_rad_s", "on_bench": 9})
    first, second = script.entries
    assert first.id == "fault0" and first.label == "faults[0]"
    assert first.bit == 0 and first.trigger.way == "at_s" and first.duration_s is None
    assert first.ramp_s == 0.0 and first.repeat is None and not first.bench_value
    assert second.id == "second" and second.label == "faults[1] (second)"
    assert second.bit == 9 and second.trigger.fault_id == 9
    assert script.seed == 0


def test_bits_default_to_the_index_or_the_bench_fault_id() -> None:
    script = load(
        STUCK,
        {"kind": "bias", "target": "p_pump_bar", "offset": 1, "on_bench": 5},
        {"kind": "bias", "target": "p_pump_bar", "offset": 1, "at_s": 0, "bit": 17},
        {"kind": "bias", "target": "p_pump_bar", "offset": 1, "at_s": 0, "bit": None},
        {"kind": "bias", "target": "p_pump_bar", "offset": 1, "on_bench": 200},
    )
    assert [entry.bit for entry in script.entries] == [0, 5, 17, None, None]


def test_a_bare_list_is_a_script_and_targets_may_be_dbc_signals() -> None:
    hooks = parse_fault_script(
        [{"kind": "bias", "target": "HstFeedbackFast.Speed", "offset": 2.0, "at_s": 0}],
        plant_config("hst"),
        "plan.yaml: steps[0].faults",
    )
    assert isinstance(hooks, FrameHooks)
    assert hooks.script.entries[0].kind.target.name == "speed_rad_s"


def test_every_kind_in_the_registry_is_a_fault_kind_with_a_family() -> None:
    families = {"sensor", "actuator", "plant", "bus"}
    for name in KINDS:
        kind = get_kind(name)
        assert issubclass(kind, FaultKind)
        assert name == kind.NAME
        assert kind.FAMILY in families
        assert kind.SUMMARY


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_every_example_loads(path: Path) -> None:
    text = path.read_text()
    # an example's name starts with its rig's
    (plant,) = [name for name in rig_names() if path.stem.startswith(f"{name}_")]
    assert text.startswith("#"), "an example opens with a comment on what it shows"
    hooks = load_fault_script(path, plant_config(plant))
    assert hooks.script.entries
    assert hooks.script.description


def test_at_least_the_examples_the_library_promises_exist() -> None:
    stems = {path.stem for path in EXAMPLES}
    assert {
        "hst_speed_sensor_stuck",
        "hst_motor_leak",
        "hst_supply_drop",
        "hst_command_silent",
        "hst_babbling_node",
        "hst_combined",
    } <= stems


@pytest.mark.parametrize(
    ("entry", "message"),
    [
        (
            {"kind": "stick", "target": "speed_rad_s", "at_s": 1},
            "faults[0]: kind: unknown kind 'stick' (did you mean `stuck`?)",
        ),
        ({"target": "speed_rad_s", "at_s": 1}, "faults[0]: kind: missing required key"),
        (
            {"kind": "effect", "target": "valve_dynamics", "set": {"gap_spool_wn_rato": 0.2}, "at_s": 1},
            "faults[0]: set.gap_spool_wn_rato: unknown key (did you mean `gap_spool_wn_ratio`?)",
        ),
        (
            {"id": "s", "kind": "stuck", "target": "sped_rad_s", "at_s": 1},
            "faults[0] (s): target: 'sped_rad_s' is not a reading of plant hst (readings: spool_pos_mA,",
        ),
        ({"kind": "stuck", "at_s": 1}, "faults[0]: target: missing required key"),
        ({"kind": "bias", "target": "speed_rad_s", "at_s": 1}, "faults[0]: offset: missing required number"),
        (
            {"kind": "bias", "target": "speed_rad_s", "offset": "x", "at_s": 1},
            "offset: must be a number, got 'x'",
        ),
        (
            {"kind": "bias", "target": "speed_rad_s", "offset": 1, "at_s": 1, "gain": 2},
            "faults[0]: gain: unknown key for kind bias (its parameters: offset)",
        ),
        (
            {"kind": "stuck", "target": "speed_rad_s"},
            "faults[0]: at_s: missing trigger: give one of at_s, when",
        ),
        (
            {"kind": "stuck", "target": "speed_rad_s", "at_s": 1, "when": "t > 1"},
            "faults[0]: when: give exactly one trigger of at_s, when, after, on_bench",
        ),
        (
            {"kind": "stuck", "target": "speed_rad_s", "when": "speed_rad_s >> 40"},
            "faults[0]: when: 'speed_rad_s >> 40': expected a number, a name or '(', found '>' at column 14",
        ),
        (
            {"kind": "stuck", "target": "speed_rad_s", "at_s": 0, "until": "spede > 1"},
            "faults[0]: until: 'spede > 1': unknown name 'spede' at column 1",
        ),
        ({"kind": "stuck", "target": "speed_rad_s", "at_s": -1}, "faults[0]: at_s: -1 is outside [0,"),
        (
            {"kind": "stuck", "target": "speed_rad_s", "at_s": 0, "delay_s": 1},
            "delay_s: an at_s trigger has its own",
        ),
        (
            {"kind": "stuck", "target": "speed_rad_s", "at_s": 0, "duration_s": 0},
            "duration_s: 0 is outside (0,",
        ),
        (
            {"kind": "stuck", "target": "speed_rad_s", "at_s": 0, "ramp_s": 1},
            "ramp_s: kind stuck has no magnitude",
        ),
        (
            {"kind": "stuck", "target": "speed_rad_s", "at_s": 0, "repeat": {"count": 2, "period_s": 1}},
            "repeat: a permanent fault cannot repeat",
        ),
        (
            {
                "kind": "stuck",
                "target": "speed_rad_s",
                "at_s": 0,
                "duration_s": 1,
                "repeat": {"count": 2, "period_s": 1},
            },
            "repeat: period_s 1 must be longer than duration_s 1",
        ),
        (
            {"kind": "stuck", "target": "speed_rad_s", "at_s": 0, "duration_s": 1, "repeat": {"count": 2}},
            "faults[0]: repeat: period_s: missing required key",
        ),
        (
            {
                "kind": "stuck",
                "target": "speed_rad_s",
                "on_bench": 1,
                "duration_s": 1,
                "repeat": {"count": 2, "period_s": 2},
            },
            "repeat: an on_bench entry repeats whenever",
        ),
        ({"kind": "stuck", "target": "speed_rad_s", "on_bench": 256}, "on_bench: 256 is outside [0, 255]"),
        (
            {"kind": "stuck", "target": "speed_rad_s", "at_s": 0, "bench_value": True},
            "bench_value: needs an on_bench",
        ),
        (
            {"kind": "silent", "target": "HstValveCmd", "on_bench": 1, "bench_value": True},
            "kind silent has no magnitude",
        ),
        ({"kind": "stuck", "target": "speed_rad_s", "at_s": 0, "bit": 24}, "bit: 24 is outside [0, 23]"),
        ({"kind": "stuck", "target": "speed_rad_s", "after": "other"}, "after: no entry has the id 'other'"),
        (
            {"id": "me", "kind": "stuck", "target": "speed_rad_s", "after": "me"},
            "after: an entry cannot follow itself",
        ),
        (
            {"kind": "stuck", "target": "speed_rad_s", "at_s": 0, "after_edge": "end"},
            "after_edge: belongs to an after",
        ),
        ({"id": "a b", "kind": "stuck", "target": "speed_rad_s", "at_s": 0}, "id: must be a name of letters"),
        (
            {"kind": "supply_drop", "target": "Psupl_Pa", "value": 5.0e5, "at_s": 0},
            "target: at full magnitude Psupl_Pa supply 500000 Pa must be above boost 1e+06 Pa",
        ),
        (
            {"kind": "supply_drop", "target": "J_kgm2", "factor": 0.5, "at_s": 0},
            "target: 'J_kgm2' is not a parameter this kind can change on plant hst (choose from: Psupl_Pa)",
        ),
        (
            {"kind": "supply_drop", "target": "Psupl_Pa", "factor": 0.5, "value": 1e6, "at_s": 0},
            "value: give exactly one of factor, offset, value",
        ),
        (
            {"kind": "supply_drop", "target": "Psupl_Pa", "at_s": 0},
            "factor: missing: give one of factor, offset, value",
        ),
        (
            {"kind": "leakage", "target": "Ripl_Nsm5", "leakage_factor": 0.5, "at_s": 0},
            "leakage_factor: 0.5 is outside [1,",
        ),
        (
            {"kind": "drop", "target": "HstSetpoint", "at_s": 0},
            "the plant neither sends nor receives 'HstSetpoint'",
        ),
        (
            {"kind": "drop", "target": "CylValveCmd", "at_s": 0},
            "'CylValveCmd' is not a message the plant sends or receives",
        ),
        (
            {"kind": "delay", "target": "HstValveCmd", "frames": 1.5, "at_s": 0},
            "frames: must be an integer, got 1.5",
        ),
        (
            {"kind": "dlc", "target": "HstValveCmd", "dlc": 8, "at_s": 0},
            "dlc: 8 is the DBC length of HstValveCmd",
        ),
        (
            {"kind": "counter_jump", "target": "HstValveCmd", "step": 16, "at_s": 0},
            "step: a step of 16 is no jump",
        ),
        (
            {"kind": "babble", "target": "HstValveCmd", "rate_hz": 100, "data": "zz", "at_s": 0},
            "data: must be hex",
        ),
        (
            {
                "kind": "babble",
                "target": "HstValveCmd",
                "rate_hz": 100,
                "values": {"speed_rad_s": 1},
                "at_s": 0,
            },
            "values.speed_rad_s: not a signal of HstValveCmd (signals: valve_current_mA)",
        ),
        (
            {"kind": "valve_stuck", "target": "speed_rad_s", "at_s": 0},
            "'speed_rad_s' is not a command (model input)",
        ),
        (
            {"kind": "slow_spool", "target": "spool_wn_rad_s", "tau_s": 0.01, "at_s": 0},
            "tau_s: does not apply to target spool_wn_rad_s (give bandwidth_factor)",
        ),
        (
            {"kind": "slow_spool", "target": "valve_current_mA", "at_s": 0},
            "tau_s: missing required number for target",
        ),
        (
            {"kind": "out_of_range", "target": "speed_rad_s", "mode": "wild", "at_s": 0},
            "mode: 'wild' is not one of clamp, raw_max",
        ),
        ("not a mapping", "faults[0]: must be a mapping, got str"),
    ],
)
def test_bad_entries_fail_at_load_naming_file_entry_and_key(entry: Any, message: str) -> None:
    text = error_of(entry)
    assert text.startswith("test.yaml: faults[0]")
    assert message in text


def test_a_cylinder_only_target_is_refused_on_the_hst() -> None:
    assert "choose from: Rlkg_Nsm5, Ripl_Nsm5" in error_of(
        {"kind": "leakage", "target": "K1_m3_s_Pa", "leakage_factor": 2, "at_s": 0}
    )
    text = error_of(
        {"kind": "leakage", "target": "K1_m3_s_Pa", "leakage_factor": 2, "at_s": 0}, plant="cylinder"
    )
    assert "K1_m3_s_Pa is 0 in this config: a factor adds no leakage" in text


def test_script_level_errors() -> None:
    assert error_of(seed=-1) == "test.yaml: seed: -1 is outside [0, 9223372036854775807]"
    assert error_of(colour=1) == "test.yaml: colour: unknown key (allowed: description, faults, seed)"
    with pytest.raises(ConfigError, match=re.escape("test.yaml: faults: missing required key")):
        FaultScript.from_data({"seed": 1}, plant_config("hst"), "test.yaml")
    with pytest.raises(ConfigError, match="faults: must be a list of fault entries, got dict"):
        FaultScript.from_data({"faults": {"kind": "stuck"}}, plant_config("hst"), "test.yaml")


def test_duplicate_ids_and_after_cycles_are_refused() -> None:
    assert "faults[1] (a): id: 'a' is also the id of faults[0] (a)" in error_of(
        {**STUCK, "id": "a"}, {**STUCK, "id": "a"}
    )
    text = error_of(
        {"id": "a", "kind": "stuck", "target": "speed_rad_s", "after": "b"},
        {"id": "b", "kind": "stuck", "target": "speed_rad_s", "after": "a"},
    )
    assert "after: the after triggers form a cycle (a -> b -> a)" in text


def test_file_errors_name_the_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=re.escape("missing.yaml: file not found")):
        load_fault_script(tmp_path / "missing.yaml", plant_config("hst"))
    broken = tmp_path / "broken.yaml"
    broken.write_text("faults:\n  - kind: stuck\n    kind: bias\n")
    with pytest.raises(
        ConfigError, match=re.escape("broken.yaml: line 3, column 5: invalid YAML: duplicate key 'kind'")
    ):
        load_fault_script(broken, plant_config("hst"))


def bad_script(tmp_path: Path) -> Path:
    path = tmp_path / "bad.yaml"
    path.write_text(
        "faults:\n  - id: leak\n    kind: leakage\n    target: Ripl\n    leakage_factor: 10\n    at_s: 1\n"
    )
    return path


EXPECTED_ERROR = "faults[0] (leak): target: 'Ripl' is not a parameter this kind can change on plant hst"


def test_run_with_a_bad_script_exits_2_with_one_error_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = bad_script(tmp_path)
    channel = f"hil_plant_faults_cli_{os.getpid()}_{next(_channels)}"
    status = main(
        ["run", "--interface", "virtual", "--channel", channel, "--simulated-time", "--faults", str(path)]
    )
    err = capsys.readouterr().err
    assert status == 2
    assert err.startswith(f"error: {path}: {EXPECTED_ERROR}")
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_simulate_with_a_bad_script_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = bad_script(tmp_path)
    status = main(
        ["simulate", "hst", "--duration", "0.1", "--out", str(tmp_path / "x.csv"), "--faults", str(path)]
    )
    err = capsys.readouterr().err
    assert status == 2
    assert err.startswith(f"error: {path}: {EXPECTED_ERROR}")
    assert not (tmp_path / "x.csv").exists()
