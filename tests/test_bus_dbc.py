"""dbc/hil_plant.dbc and hil_plant.bus.dbc: strict loading, the contract's content, bus load."""

from __future__ import annotations

from pathlib import Path

import pytest

from hil_plant.bus.dbc import (
    Dbc,
    bus_load,
    cycle_time_ms,
    default_dbc_path,
    e2e_data_id,
    frame_bits,
    load_dbc,
    messages_of_plant,
    plant_bus_loads,
    plant_names,
    plant_scope,
)
from hil_plant.bus.plant_maps import default_signal_map_configs
from hil_plant.errors import DbcError

FILES = Path(__file__).parent / "files"


@pytest.fixture(scope="module")
def dbc() -> Dbc:
    return load_dbc()


def test_default_dbc_is_the_repository_file() -> None:
    assert default_dbc_path() == Path(__file__).resolve().parents[1] / "dbc" / "hil_plant.dbc"
    assert default_dbc_path().is_file()


def test_dbc_loads_strict_with_classic_standard_8_byte_frames(dbc: Dbc) -> None:
    assert len(dbc.messages) >= 10
    for message in dbc.messages:
        assert not message.is_extended_frame, message.name
        assert not message.is_fd, message.name
        assert message.length == 8, message.name
        assert message.frame_id <= 0x7FF


def test_every_message_is_e2e_protected_with_a_distinct_data_id(dbc: Dbc) -> None:
    data_ids = set()
    for message in dbc.messages:
        names = {s.name for s in message.signals}
        assert {"Crc", "AliveCounter"} <= names, message.name
        crc = message.get_signal_by_name("Crc")
        counter = message.get_signal_by_name("AliveCounter")
        assert (crc.start, crc.length) == (0, 8)
        assert (counter.start, counter.length) == (8, 4)
        data_ids.add(e2e_data_id(message))
    assert len(data_ids) == len(dbc.messages)


def test_cycle_times(dbc: Dbc) -> None:
    cycles = {m.name: cycle_time_ms(m) for m in dbc.messages}
    assert cycles["HstValveCmd"] == 1.0
    assert cycles["CylValveCmd"] == 1.0
    assert cycles["HstFeedbackFast"] == 1.0
    assert cycles["CylFeedbackFast"] == 1.0
    assert cycles["MtsPositionCmd"] == 1.0
    assert cycles["MtsFeedbackFast"] == 1.0
    assert cycles["FaultTrigger"] is None  # sent on event
    assert all(c is None or 1.0 <= c <= 100.0 for c in cycles.values())


def test_senders_follow_the_architecture(dbc: Dbc) -> None:
    senders = {m.name: tuple(m.senders) for m in dbc.messages}
    assert senders["HstValveCmd"] == ("Controller",)
    assert senders["CylValveCmd"] == ("Controller",)
    assert senders["MtsPositionCmd"] == ("Controller",)
    assert senders["MtsFeedbackFast"] == ("Plant",)
    assert senders["PlantStatus"] == ("Plant",)
    for name in ("PlantControl", "FaultTrigger", "HstLoadSetpoint", "CylLoadSetpoint"):
        assert senders[name] == ("TestBench",)
    for name in ("HstSetpoint", "CylSetpoint", "MtsSetpoint"):
        assert senders[name] == ("TestBench",)
        receivers = {r for s in dbc.message(name).signals for r in s.receivers}
        assert receivers == {"Controller"}


def test_plant_scopes(dbc: Dbc) -> None:
    assert plant_names(dbc) == ["hst", "cylinder", "mts_press"]
    assert plant_scope(dbc.message("PlantStatus")) == "shared"
    hst = {m.name for m in messages_of_plant(dbc, "hst")}
    cylinder = {m.name for m in messages_of_plant(dbc, "cylinder")}
    assert "HstValveCmd" in hst and "HstValveCmd" not in cylinder
    assert "CylValveCmd" in cylinder and "CylValveCmd" not in hst
    assert {"PlantStatus", "PlantControl", "FaultTrigger"} <= hst & cylinder
    press = {m.name for m in messages_of_plant(dbc, "mts_press")}
    assert {"MtsPositionCmd", "MtsFeedbackFast", "MtsSetpoint"} <= press
    assert not press & {"HstValveCmd", "CylValveCmd"}
    assert {"PlantStatus", "PlantControl", "FaultTrigger"} <= press


def test_every_mapped_signal_comment_starts_with_its_canonical_name(dbc: Dbc) -> None:
    for config in default_signal_map_configs().values():
        for role in ("commands", "readings", "setpoints"):
            for canonical_name, value in config[role].items():
                dbc_name = value["signal"] if isinstance(value, dict) else value
                message_name, signal_name = dbc_name.split(".")
                signal = dbc.message(message_name).get_signal_by_name(signal_name)
                assert (signal.comment or "").startswith(f"{canonical_name}:"), dbc_name


@pytest.mark.parametrize(
    ("dbc_name", "must_cover"),
    [
        ("HstValveCmd.ValveCurrent", (-20.0, 20.0)),
        ("CylValveCmd.SpoolCmd", (-100.0, 100.0)),
        ("HstFeedbackFast.Speed", (-500.0, 500.0)),
        ("HstFeedbackFast.PMotorIn", (0.0, 250.0)),
        ("HstFeedbackFast.PMotorOut", (0.0, 250.0)),
        ("HstFeedbackSlow.PPump", (0.0, 250.0)),
        ("HstFeedbackSlow.ShaftAngle", (0.0, 6.28318)),
        ("CylFeedbackFast.Position", (0.0, 200.0)),
        ("CylFeedbackFast.PA", (0.0, 250.0)),
        ("CylFeedbackFast.PB", (0.0, 250.0)),
        ("CylFeedbackSlow.PSupply", (0.0, 250.0)),
        ("CylFeedbackSlow.Velocity", (-1000.0, 1000.0)),
        ("HstLoadSetpoint.LoadResistance", (1e9, 1e12)),
        ("CylLoadSetpoint.LoadMass", (1.0, 50.0)),
        ("HstSetpoint.SpeedSetpoint", (-500.0, 500.0)),
        ("CylSetpoint.PositionSetpoint", (0.0, 200.0)),
        # the press's runs in data/mts_mr_damper stay within +-2.4 mm and +-2.1 kN
        ("MtsPositionCmd.PositionCmd", (-20.0, 20.0)),
        ("MtsFeedbackFast.Position", (-20.0, 20.0)),
        ("MtsFeedbackFast.Force", (-5000.0, 5000.0)),
        ("MtsSetpoint.PositionSetpoint", (-20.0, 20.0)),
    ],
)
def test_ranges_cover_the_plant_envelope(dbc: Dbc, dbc_name: str, must_cover: tuple[float, float]) -> None:
    message_name, signal_name = dbc_name.split(".")
    signal = dbc.message(message_name).get_signal_by_name(signal_name)
    assert signal.minimum is not None and signal.maximum is not None
    assert signal.minimum <= must_cover[0]
    assert signal.maximum >= must_cover[1]


def test_status_carries_state_table_and_at_least_16_fault_bits(dbc: Dbc) -> None:
    status = dbc.message("PlantStatus")
    state = status.get_signal_by_name("State")
    assert state.choices is not None
    labels = {str(v) for v in state.choices.values()}
    assert {"Running", "Safe", "Fault"} <= labels
    assert status.get_signal_by_name("ActiveFaults").length >= 16
    assert status.get_signal_by_name("RxTimeout").length == 1
    assert status.get_signal_by_name("OverrunCount").length >= 8


def test_frame_bits_match_the_textbook_figures() -> None:
    assert frame_bits(8, stuffing="none") == 111
    assert frame_bits(8) == 135
    assert frame_bits(8, extended_id=True, stuffing="none") == 131
    assert frame_bits(8, extended_id=True) == 160
    assert frame_bits(0) == 55
    with pytest.raises(ValueError):
        frame_bits(9)


@pytest.mark.parametrize("plant", ["hst", "cylinder", "mts_press"])
def test_bus_load_at_1_khz_on_500_kbit_is_at_most_60_percent(dbc: Dbc, plant: str) -> None:
    (load,) = plant_bus_loads(dbc, 500_000, loop_rate_hz=1000.0, plants=[plant])
    assert load.plant == plant
    assert load.stuffing == "worst"
    assert 0 < load.load_pct <= 60.0
    # The fast pair (command + fast readings) goes every loop frame.
    rates = {m.name: m.frames_per_s for m in load.messages}
    fast = {"hst": "HstFeedbackFast", "cylinder": "CylFeedbackFast", "mts_press": "MtsFeedbackFast"}[plant]
    assert rates[fast] == 1000.0
    assert load.event_messages == ("FaultTrigger",)


def test_bus_load_arithmetic(dbc: Dbc) -> None:
    message = dbc.message("HstFeedbackFast")
    load = bus_load([message], 500_000, loop_rate_hz=1000.0)
    assert load.frames_per_s == 1000.0
    assert load.bits_per_s == 135_000.0
    assert load.load_pct == pytest.approx(27.0)
    # The plant sends no faster than its loop: at 500 Hz the 1 ms message goes 500 times a second.
    assert bus_load([message], 500_000, loop_rate_hz=500.0).frames_per_s == 500.0
    # A controller's message keeps its own cycle whatever the plant loop does.
    command = dbc.message("HstValveCmd")
    assert bus_load([command], 500_000, loop_rate_hz=500.0).frames_per_s == 1000.0
    assert load.as_dict()["messages"][0]["name"] == "HstFeedbackFast"


def test_missing_file_is_a_dbc_error(tmp_path: Path) -> None:
    path = tmp_path / "nope.dbc"
    with pytest.raises(DbcError) as info:
        load_dbc(path)
    assert info.value.where == str(path)
    assert "no such file" in info.value.what


@pytest.mark.parametrize(
    ("fixture", "what"),
    [
        ("broken_signal_outside_frame.dbc", "does not fit"),
        ("broken_syntax.dbc", "Invalid syntax"),
    ],
)
def test_broken_dbc_is_a_dbc_error_naming_the_file(fixture: str, what: str) -> None:
    path = FILES / fixture
    with pytest.raises(DbcError) as info:
        load_dbc(path)
    assert info.value.where == str(path)
    assert what in info.value.what
    assert str(info.value).startswith(f"{path}: ")


def test_empty_file_is_a_dbc_error(tmp_path: Path) -> None:
    path = tmp_path / "empty.dbc"
    path.write_text("")
    with pytest.raises(DbcError) as info:
        load_dbc(path)
    assert info.value.where == str(path)


def test_unknown_message_is_a_dbc_error(dbc: Dbc) -> None:
    with pytest.raises(DbcError, match="no message named 'Nope'"):
        dbc.message("Nope")
