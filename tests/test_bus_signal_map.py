"""hil_plant.bus.signal_map and plant_maps: every canonical name mapped, bad maps named clearly."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest

from hil_plant.bus.dbc import Dbc, load_dbc
from hil_plant.bus.plant_maps import default_signal_map, default_signal_map_config
from hil_plant.bus.signal_map import SignalMap
from hil_plant.errors import ConfigError, DbcError

FILES = Path(__file__).parent / "files"

# The architecture's table of canonical names, per plant.
CANONICAL_COMMANDS = {
    "hst": ["valve_current_mA", "load_resistance_Nsm5"],
    "cylinder": ["valve_cmd_pct", "load_mass_kg", "load_force_N"],
    "mts_press": ["position_cmd_mm"],
}
CANONICAL_READINGS = {
    "hst": [
        "spool_pos_mA",
        "p_motor_in_bar",
        "p_motor_out_bar",
        "p_pump_bar",
        "speed_rad_s",
        "angle_rad",
        "flow_in_lpm",
        "flow_out_lpm",
        "torque_load_Nm",
    ],
    "cylinder": [
        "spool_pos_pct",
        "p_a_bar",
        "p_b_bar",
        "p_supply_bar",
        "position_mm",
        "velocity_mm_s",
    ],
    "mts_press": ["position_mm", "force_N"],
}
STATUS_READINGS = ["plant_state", "rx_timeout", "overrun_count", "active_faults"]
BENCH_COMMANDS = ["bench_command", "fault_id", "fault_on", "fault_value"]
SETPOINTS = {
    "hst": ["speed_setpoint_rad_s"],
    "cylinder": ["position_setpoint_mm"],
    "mts_press": ["position_setpoint_mm"],
}


@pytest.fixture(scope="module")
def dbc() -> Dbc:
    return load_dbc()


@pytest.mark.parametrize("plant", ["hst", "cylinder", "mts_press"])
def test_every_canonical_name_is_mapped(dbc: Dbc, plant: str) -> None:
    signal_map = default_signal_map(plant, dbc)
    assert set(signal_map.names("commands")) == set(CANONICAL_COMMANDS[plant] + BENCH_COMMANDS)
    assert set(signal_map.names("readings")) == set(CANONICAL_READINGS[plant] + STATUS_READINGS)
    assert set(signal_map.names("setpoints")) == set(SETPOINTS[plant])


@pytest.mark.parametrize("plant", ["hst", "cylinder", "mts_press"])
def test_units_in_the_dbc_agree_with_the_canonical_names(dbc: Dbc, plant: str) -> None:
    suffix_units = {
        "_bar": "bar",
        "_mA": "mA",
        "_pct": "%",
        "_rad_s": "rad/s",
        "_rad": "rad",
        "_lpm": "l/min",
        "_Nm": "N.m",
        "_mm_s": "mm/s",
        "_mm": "mm",
        "_kg": "kg",
        "_N": "N",
        "_Nsm5": "N.s/m^5",
    }
    for name, ref in default_signal_map(plant, dbc).signals.items():
        for suffix, unit in sorted(suffix_units.items(), key=lambda kv: -len(kv[0])):
            if name.endswith(suffix):
                assert ref.unit == unit, name
                break


@pytest.mark.parametrize("plant", ["hst", "cylinder", "mts_press"])
def test_readings_and_commands_live_in_separate_messages_sent_by_the_right_node(dbc: Dbc, plant: str) -> None:
    signal_map = default_signal_map(plant, dbc)
    for name in signal_map.messages("readings"):
        assert dbc.message(name).senders == ["Plant"]
    for name in signal_map.messages("commands"):
        assert dbc.message(name).senders in (["Controller"], ["TestBench"])
    for name in signal_map.messages("setpoints"):
        assert dbc.message(name).senders == ["TestBench"]
    layouts = signal_map.e2e_layouts
    assert all(layout.crc_byte_index == 0 for layout in layouts.values())
    assert all(layout.counter_modulo == 16 for layout in layouts.values())


def test_angle_wraps_over_one_revolution(dbc: Dbc) -> None:
    ref = default_signal_map("hst", dbc).signals["angle_rad"]
    assert ref.wrap_period == pytest.approx(2 * math.pi)
    assert ref.minimum == 0.0 and ref.maximum >= 2 * math.pi


def test_unknown_plant_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="unknown rig 'pump'; known: cylinder, hst, mts_press"):
        default_signal_map_config("pump")


def _with(config: dict[str, Any], role: str, name: str, value: Any) -> dict[str, Any]:
    config[role][name] = value
    return config


def test_missing_signal_names_the_key_path_and_the_dbc_file(dbc: Dbc) -> None:
    config = _with(default_signal_map_config("hst"), "readings", "speed_rad_s", "HstFeedbackFast.Nope")
    with pytest.raises(DbcError) as info:
        SignalMap.from_config(config, dbc, where="plant.bus")
    assert info.value.where == dbc.path
    assert "plant.bus.readings.speed_rad_s" in info.value.what
    assert "'Nope'" in info.value.what and "'HstFeedbackFast'" in info.value.what


def test_missing_message_names_the_key_path_and_the_dbc_file(dbc: Dbc) -> None:
    config = _with(default_signal_map_config("cylinder"), "commands", "valve_cmd_pct", "Nope.Sig")
    with pytest.raises(DbcError) as info:
        SignalMap.from_config(config, dbc)
    assert info.value.where == dbc.path
    assert info.value.what.startswith("bus.commands.valve_cmd_pct: no message 'Nope'")


def test_wrapped_entry_with_a_missing_signal_names_the_signal_key(dbc: Dbc) -> None:
    config = _with(
        default_signal_map_config("hst"),
        "readings",
        "angle_rad",
        {"signal": "HstFeedbackSlow.Angle", "wrap_period": 6.3},
    )
    with pytest.raises(DbcError, match=r"bus\.readings\.angle_rad\.signal: no signal 'Angle'"):
        SignalMap.from_config(config, dbc)


@pytest.mark.parametrize(
    ("value", "key_path", "what"),
    [
        ("HstFeedbackFast", "bus.readings.speed_rad_s", "expected 'Message.Signal'"),
        ("A.B.C", "bus.readings.speed_rad_s", "expected 'Message.Signal'"),
        (42, "bus.readings.speed_rad_s", "expected 'Message.Signal'"),
        (
            {"signal": "HstFeedbackFast.Speed", "wrap": 1},
            "bus.readings.speed_rad_s.wrap",
            "unknown",
        ),
        (
            {"signal": "HstFeedbackFast.Speed", "wrap_period": -1.0},
            "bus.readings.speed_rad_s.wrap_period",
            "positive",
        ),
        ("HstFeedbackFast.Crc", "bus.readings.speed_rad_s", "E2E signal"),
        ("HstFeedbackFast.PMotorIn", "bus.readings.p_motor_in_bar", "already mapped by"),
        ("HstValveCmd.ValveCurrent", "bus.readings.speed_rad_s", "already mapped"),
    ],
)
def test_malformed_entries_are_config_errors(dbc: Dbc, value: Any, key_path: str, what: str) -> None:
    config = _with(default_signal_map_config("hst"), "readings", "speed_rad_s", value)
    with pytest.raises(ConfigError) as info:
        SignalMap.from_config(config, dbc)
    assert info.value.where == key_path
    assert what in info.value.what


def test_a_message_cannot_be_both_received_and_sent(dbc: Dbc) -> None:
    config = default_signal_map_config("hst")
    config["readings"]["extra_mA"] = "HstValveCmd.Crc"  # E2E signal: refused first
    with pytest.raises(ConfigError, match="E2E signal"):
        SignalMap.from_config(config, dbc)
    config = default_signal_map_config("hst")
    del config["commands"]["valve_current_mA"]
    config["readings"]["valve_echo_mA"] = "HstValveCmd.ValveCurrent"
    config["commands"]["valve_current_mA"] = "HstValveCmd.ValveCurrent"
    with pytest.raises(ConfigError, match=r"already mapped|already in bus\.readings"):
        SignalMap.from_config(config, dbc)


def test_message_in_two_roles_is_refused(dbc: Dbc) -> None:
    config = {
        "commands": {"valve_current_mA": "HstValveCmd.ValveCurrent"},
        "readings": {"speed_rad_s": "HstFeedbackFast.Speed", "p_in": "HstFeedbackFast.PMotorIn"},
        "setpoints": {"p_out": "HstFeedbackFast.PMotorOut"},
    }
    with pytest.raises(ConfigError) as info:
        SignalMap.from_config(config, dbc)
    assert info.value.where == "bus.setpoints.p_out"
    assert "already in bus.readings" in info.value.what


@pytest.mark.parametrize(
    ("config", "key_path"),
    [
        ({"command": {}}, "bus.command"),
        ({"commands": []}, "bus.commands"),
        (
            {"commands": {"valve_current_mA": "HstValveCmd.ValveCurrent"}, "e2e": {"crc": "X"}},
            "bus.e2e.crc",
        ),
        (
            {
                "commands": {"valve_current_mA": "HstValveCmd.ValveCurrent"},
                "e2e": {"max_counter_jump": 0},
            },
            "bus.e2e.max_counter_jump",
        ),
        ({}, "bus"),
        ([], "bus"),
    ],
)
def test_malformed_sections_are_config_errors(dbc: Dbc, config: Any, key_path: str) -> None:
    with pytest.raises(ConfigError) as info:
        SignalMap.from_config(config, dbc)
    assert info.value.where == key_path


def test_e2e_can_be_turned_off(dbc: Dbc) -> None:
    config = {
        "commands": {"valve_current_mA": "HstValveCmd.ValveCurrent"},
        "e2e": {"crc_signal": None, "counter_signal": None, "max_counter_jump": 3},
    }
    signal_map = SignalMap.from_config(config, dbc)
    layout = signal_map.e2e_layouts["HstValveCmd"]
    assert layout.crc_byte_index is None and layout.counter_signal is None
    assert signal_map.e2e.max_counter_jump == 3


def test_misaligned_crc_is_a_dbc_error() -> None:
    dbc = load_dbc(FILES / "e2e_misaligned_crc.dbc")
    with pytest.raises(DbcError) as info:
        SignalMap.from_config({"commands": {"valve_current_mA": "HstValveCmd.ValveCurrent"}}, dbc)
    assert info.value.where == dbc.path
    assert "byte-aligned" in info.value.what


def test_motorola_layout_and_8_bit_counter() -> None:
    dbc = load_dbc(FILES / "motorola_extended.dbc")
    signal_map = SignalMap.from_config(
        {
            "commands": {"valve_current_mA": "ValveCmdX.ValveCurrent"},
            "readings": {"speed_rad_s": "FeedbackX.Speed", "p_bar": "FeedbackX.PressureF"},
        },
        dbc,
    )
    assert signal_map.e2e_layouts["ValveCmdX"].counter_modulo == 256
    assert signal_map.e2e_layouts["ValveCmdX"].crc_byte_index == 0
    assert signal_map.signals["p_bar"].is_float
