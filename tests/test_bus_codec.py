"""hil_plant.bus.codec and packing: round trips, clamping, and every kind of bad frame."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import can
import numpy as np
import pytest
from cantools.database.can import Message
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hil_plant.bus.codec import ControllerCodec, FrameCodec, PlantCodec
from hil_plant.bus.dbc import Dbc, e2e_data_id, load_dbc
from hil_plant.bus.e2e import crc_ok, e2e_crc
from hil_plant.bus.packing import CantoolsPacker, IntelPacker, compile_packer
from hil_plant.bus.plant_maps import default_signal_map
from hil_plant.bus.signal_map import SignalMap

FILES = Path(__file__).parent / "files"
PLANTS = ("hst", "cylinder", "mts_press")

DBC = load_dbc()
MAPS = {plant: default_signal_map(plant, DBC) for plant in PLANTS}


def sender_of_commands(signal_map: SignalMap) -> FrameCodec:
    """Controller and test bench together: sends every command message the plant receives."""
    return FrameCodec(
        signal_map,
        tx_messages=signal_map.messages("commands"),
        rx_messages=signal_map.messages("readings"),
    )


def raw_frame(
    dbc: Dbc,
    message_name: str,
    raw: dict[str, Any],
    *,
    counter: int,
    crc: bool = True,
    **message_kwargs: Any,
) -> can.Message:
    """A frame built with cantools alone (independent of the codec), with counter and CRC."""
    message = dbc.message(message_name)
    values = {s.name: 0 for s in message.signals}
    values.update(raw)
    values["AliveCounter"] = counter
    payload = bytearray(message.encode(values, scaling=False, strict=False))
    if crc:
        payload[0] = e2e_crc(payload, 0, e2e_data_id(message))
    kwargs: dict[str, Any] = {
        "arbitration_id": message.frame_id,
        "is_extended_id": False,
        "data": payload,
    }
    kwargs.update(message_kwargs)
    return can.Message(**kwargs)


def value_strategy(signal_map: SignalMap, names: tuple[str, ...]) -> st.SearchStrategy[dict]:
    refs = signal_map.signals
    return st.fixed_dictionaries(
        {
            name: st.floats(
                min_value=refs[name].minimum,
                max_value=refs[name].maximum,
                allow_nan=False,
                allow_infinity=False,
            )
            for name in names
        }
    )


def assert_within_one_lsb(signal_map: SignalMap, sent: dict[str, float], got: dict[str, float]) -> None:
    for name, value in sent.items():
        ref = signal_map.signals[name]
        error = got[name] - value
        if ref.wrap_period is not None:
            error = math.remainder(error, ref.wrap_period)
        if ref.is_float:  # IEEE float32: one LSB is the spacing of float32 numbers at the value
            assert abs(error) <= float(np.spacing(np.float32(abs(value)))), name
        else:
            assert abs(error) <= ref.lsb * (1 + 1e-9), name


# --------------------------------------------------------------------------- packing


def _raw_strategy(message: Message) -> st.SearchStrategy[dict]:
    fields: dict[str, st.SearchStrategy[Any]] = {}
    for signal in message.signals:
        if signal.is_float:
            fields[signal.name] = st.floats(width=32, allow_nan=False, allow_infinity=False)
        elif signal.is_signed:
            half = 2 ** (signal.length - 1)
            fields[signal.name] = st.integers(-half, half - 1)
        else:
            fields[signal.name] = st.integers(0, 2**signal.length - 1)
    return st.fixed_dictionaries(fields)


ALL_MESSAGES = [*DBC.messages, *load_dbc(FILES / "motorola_extended.dbc").messages]


@pytest.mark.parametrize("message", ALL_MESSAGES, ids=lambda m: m.name)
@settings(max_examples=50, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_packer_agrees_with_cantools(message: Message, data: st.DataObject) -> None:
    raw = data.draw(_raw_strategy(message))
    packer = compile_packer(message)
    ordered = [raw[s.name] for s in message.signals]
    expected = message.encode(raw, scaling=False, strict=False)
    assert bytes(packer.pack(ordered)) == expected
    unpacked = packer.unpack(expected)
    decoded = message.decode(expected, decode_choices=False, scaling=False)
    assert isinstance(decoded, dict)
    assert unpacked == [decoded[s.name] for s in message.signals]


def test_intel_messages_use_the_fast_packer() -> None:
    assert all(isinstance(compile_packer(m), IntelPacker) for m in DBC.messages)
    motorola = load_dbc(FILES / "motorola_extended.dbc")
    assert all(isinstance(compile_packer(m), CantoolsPacker) for m in motorola.messages)


# --------------------------------------------------------------------------- sending


@pytest.mark.parametrize("plant", PLANTS)
def test_encoded_frames_are_classic_protected_and_counting(plant: str) -> None:
    codec = PlantCodec(MAPS[plant])
    for expected_counter in range(20):
        for frame in codec.encode_readings({}):
            message = DBC.database.get_message_by_frame_id(frame.arbitration_id)
            assert frame.dlc == len(frame.data) == 8
            assert not frame.is_extended_id and not frame.is_fd and not frame.is_remote_frame
            assert crc_ok(frame.data, 0, e2e_data_id(message))
            assert frame.data[1] & 0x0F == expected_counter % 16
    assert codec.counters.sent == 20 * len(codec.tx_message_names)


@pytest.mark.parametrize("plant", PLANTS)
@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_readings_round_trip_within_one_lsb(plant: str, data: st.DataObject) -> None:
    signal_map = MAPS[plant]
    plant_codec = PlantCodec(signal_map)
    controller = ControllerCodec(signal_map)
    readings = data.draw(value_strategy(signal_map, plant_codec.reading_names))
    frames = plant_codec.encode_readings(readings)
    assert controller.decode_all(frames) == list(plant_codec.tx_message_names)
    assert_within_one_lsb(signal_map, readings, controller.readings)
    assert not any(plant_codec.counters.saturations.values())
    assert controller.counters.accepted == len(frames) == controller.counters.received


@pytest.mark.parametrize("plant", PLANTS)
@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_commands_round_trip_within_one_lsb(plant: str, data: st.DataObject) -> None:
    signal_map = MAPS[plant]
    sender = sender_of_commands(signal_map)
    plant_codec = PlantCodec(signal_map)
    commands = data.draw(value_strategy(signal_map, plant_codec.command_names))
    frames = sender.encode(commands)
    accepted = [plant_codec.decode_command(frame) for frame in frames]
    assert accepted == list(signal_map.messages("commands"))
    assert_within_one_lsb(signal_map, commands, plant_codec.commands)
    for name, value in plant_codec.commands.items():
        assert plant_codec.received_array[plant_codec.rx_index(name)] == value


@pytest.mark.parametrize("plant", PLANTS)
def test_limits_of_every_signal_survive_the_round_trip(plant: str) -> None:
    signal_map = MAPS[plant]
    for pick in (lambda ref: ref.minimum, lambda ref: ref.maximum):
        plant_codec = PlantCodec(signal_map)
        controller = ControllerCodec(signal_map)
        sender = sender_of_commands(signal_map)
        values = {name: pick(ref) for name, ref in signal_map.signals.items()}
        controller.decode_all(plant_codec.encode_readings(values))
        plant_codec.decode_all(sender.encode(values))
        assert controller.counters.out_of_range == plant_codec.counters.out_of_range == 0
        assert controller.counters.accepted == len(plant_codec.tx_message_names)
        assert plant_codec.counters.accepted == len(sender.tx_message_names)
        assert not any(plant_codec.counters.saturations.values())


def test_array_and_mapping_give_the_same_frames() -> None:
    signal_map = MAPS["hst"]
    by_name, by_array = PlantCodec(signal_map), PlantCodec(signal_map)
    readings = {name: 0.37 * (i + 1) for i, name in enumerate(by_name.reading_names)}
    array = np.array([readings[name] for name in by_array.reading_names])
    for name in by_name.reading_names:
        assert array[by_name.tx_index(name)] == readings[name]
    frames_dict = by_name.encode_readings(readings)
    frames_array = by_array.encode_readings(array)
    assert [bytes(f.data) for f in frames_dict] == [bytes(f.data) for f in frames_array]


def test_clamping_counts_saturations_and_never_raises() -> None:
    signal_map = MAPS["hst"]
    plant_codec = PlantCodec(signal_map)
    controller = ControllerCodec(signal_map)
    readings = {
        "p_motor_in_bar": 1e6,
        "p_motor_out_bar": -50.0,
        "speed_rad_s": math.inf,
        "p_pump_bar": -math.inf,
        "torque_load_Nm": math.nan,
        "flow_in_lpm": 12.5,
    }
    controller.decode_all(plant_codec.encode_readings(readings))
    saturations = plant_codec.counters.saturations
    assert saturations["p_motor_in_bar"] == 1
    assert saturations["p_motor_out_bar"] == 1
    assert saturations["speed_rad_s"] == 1
    assert saturations["p_pump_bar"] == 1
    assert saturations["flow_in_lpm"] == 0
    assert plant_codec.counters.non_finite["torque_load_Nm"] == 1
    got = controller.readings
    assert got["p_motor_in_bar"] == pytest.approx(320.0)
    assert got["p_motor_out_bar"] == pytest.approx(-1.0)
    assert got["speed_rad_s"] == pytest.approx(500.0)
    assert got["p_pump_bar"] == pytest.approx(-1.0)
    assert got["torque_load_Nm"] == 0.0  # NaN goes out as the start value
    assert got["flow_in_lpm"] == pytest.approx(12.5)
    assert controller.counters.accepted == len(plant_codec.tx_message_names)
    # Counting goes on per frame: a second saturated frame counts again.
    plant_codec.encode_readings({"p_motor_in_bar": 400.0})
    assert saturations["p_motor_in_bar"] == 2


def test_missing_values_hold_the_last_sent() -> None:
    signal_map = MAPS["cylinder"]
    plant_codec = PlantCodec(signal_map)
    controller = ControllerCodec(signal_map)
    controller.decode_all(plant_codec.encode_readings({"position_mm": 120.0, "p_a_bar": 30.0}))
    controller.decode_all(plant_codec.encode_readings({"position_mm": 121.0}))
    assert controller.readings["position_mm"] == pytest.approx(121.0)
    assert controller.readings["p_a_bar"] == pytest.approx(30.0)


@pytest.mark.parametrize(
    ("angle_rad", "expected_rad"),
    [(2 * math.pi + 0.5, 0.5), (-0.5, 2 * math.pi - 0.5), (1000.0, 1000.0 % (2 * math.pi))],
)
def test_angle_wraps_instead_of_saturating(angle_rad: float, expected_rad: float) -> None:
    plant_codec = PlantCodec(MAPS["hst"])
    controller = ControllerCodec(MAPS["hst"])
    controller.decode_all(plant_codec.encode_readings({"angle_rad": angle_rad}))
    assert controller.readings["angle_rad"] == pytest.approx(expected_rad, abs=1e-4)
    assert plant_codec.counters.saturations["angle_rad"] == 0


def test_float_signal_limits_stay_inside_after_float32_rounding() -> None:
    sender = sender_of_commands(MAPS["hst"])
    plant_codec = PlantCodec(MAPS["hst"])
    for value in (1e9, 1e12, 1e12 - 1.0, 1e9 + 1.0, 3e13, 1.0):
        plant_codec.decode_all(sender.encode({"load_resistance_Nsm5": value}, ["HstLoadSetpoint"]))
        assert 1e9 <= plant_codec.commands["load_resistance_Nsm5"] <= 1e12
    assert plant_codec.counters.accepted == 6
    assert sender.counters.saturations["load_resistance_Nsm5"] == 2


def test_start_values_before_any_frame() -> None:
    hst, cylinder = PlantCodec(MAPS["hst"]), PlantCodec(MAPS["cylinder"])
    assert hst.commands["valve_current_mA"] == 0.0
    assert hst.commands["load_resistance_Nsm5"] == 5e9  # GenSigStartValue
    assert cylinder.commands["load_mass_kg"] == pytest.approx(1.0)
    assert cylinder.commands["valve_cmd_pct"] == 0.0


def test_controller_codec_sends_only_the_controllers_messages() -> None:
    assert ControllerCodec(MAPS["hst"]).tx_message_names == ("HstValveCmd",)
    assert ControllerCodec(MAPS["cylinder"]).tx_message_names == ("CylValveCmd",)
    assert ControllerCodec(MAPS["mts_press"]).tx_message_names == ("MtsPositionCmd",)
    controller = ControllerCodec(MAPS["hst"])
    assert "speed_setpoint_rad_s" in controller.reading_names
    assert controller.command_names == ("valve_current_mA",)


def test_controller_round_trip_through_encode_commands() -> None:
    controller = ControllerCodec(MAPS["cylinder"])
    plant_codec = PlantCodec(MAPS["cylinder"])
    for step in range(40):
        (frame,) = controller.encode_commands({"valve_cmd_pct": step - 20.0})
        assert plant_codec.decode_command(frame) == "CylValveCmd"
        assert plant_codec.commands["valve_cmd_pct"] == pytest.approx(step - 20.0)


# --------------------------------------------------------------------------- receiving


def primed_plant_codec() -> PlantCodec:
    """A plant codec that has accepted one valve command (counter 0, 3 mA)."""
    codec = PlantCodec(MAPS["hst"])
    first = raw_frame(DBC, "HstValveCmd", {"ValveCurrent": 3000}, counter=0)
    assert codec.decode(first) == "HstValveCmd"
    return codec


def _valid(counter: int = 1, current_raw: int = 7000, **kwargs: Any) -> can.Message:
    return raw_frame(DBC, "HstValveCmd", {"ValveCurrent": current_raw}, counter=counter, **kwargs)


def _short() -> can.Message:
    frame = _valid()
    return can.Message(arbitration_id=frame.arbitration_id, is_extended_id=False, data=frame.data[:4])


def _dlc_lies() -> can.Message:
    frame = _valid()
    return can.Message(arbitration_id=frame.arbitration_id, is_extended_id=False, data=frame.data, dlc=6)


def _bad_crc() -> can.Message:
    frame = _valid()
    frame.data[3] ^= 0x10
    return frame


def _bad_float(value: float) -> can.Message:
    return raw_frame(DBC, "HstLoadSetpoint", {"LoadResistance": value}, counter=0)


BAD_FRAMES = {
    "short_dlc": (_short, "wrong_length"),
    "dlc_not_data_length": (_dlc_lies, "wrong_length"),
    "long_frame": (
        lambda: can.Message(arbitration_id=0x100, is_extended_id=False, data=bytes(8), dlc=9),
        "wrong_length",
    ),
    "bad_checksum": (_bad_crc, "bad_crc"),
    "no_checksum": (lambda: _valid(crc=False), "bad_crc"),
    "stale_counter": (lambda: _valid(counter=0), "stale_counter"),
    "jumping_counter": (lambda: _valid(counter=5), "counter_jump"),
    "backwards_counter": (lambda: _valid(counter=15), "counter_jump"),
    "unknown_id": (lambda: _valid(arbitration_id=0x7FF), "unknown_id"),
    "setpoint_not_for_the_plant": (
        lambda: raw_frame(DBC, "HstSetpoint", {"SpeedSetpoint": 100}, counter=0),
        "unknown_id",
    ),
    "extended_id_of_a_standard_message": (
        lambda: _valid(is_extended_id=True),
        "id_type_mismatch",
    ),
    "out_of_range_raw": (lambda: _valid(current_raw=30000), "out_of_range"),
    "out_of_range_negative_raw": (lambda: _valid(current_raw=-25001), "out_of_range"),
    "float_below_range": (lambda: _bad_float(1e8), "out_of_range"),
    "float_nan": (lambda: _bad_float(math.nan), "out_of_range"),
    "float_inf": (lambda: _bad_float(math.inf), "out_of_range"),
    "remote_frame": (
        lambda: can.Message(arbitration_id=0x100, is_extended_id=False, is_remote_frame=True, dlc=8),
        "remote_frame",
    ),
    "error_frame": (lambda: can.Message(is_error_frame=True), "error_frame"),
    "fd_frame": (lambda: _valid(is_fd=True), "fd_frame"),
}


@pytest.mark.parametrize("kind", BAD_FRAMES, ids=list(BAD_FRAMES))
def test_each_bad_frame_is_counted_and_changes_nothing_else(kind: str) -> None:
    make, counter_name = BAD_FRAMES[kind]
    codec = primed_plant_codec()
    before_values = dict(codec.commands)
    before_array = codec.received_array.copy()
    before_counts = codec.counters.as_dict()
    assert codec.decode(make()) is None
    after_counts = codec.counters.as_dict()
    changed = {k for k in after_counts if after_counts[k] != before_counts[k]}
    expected = {counter_name, "received"} | ({"rejected"} if counter_name != "unknown_id" else set())
    assert changed == expected
    assert after_counts[counter_name] == before_counts[counter_name] + 1
    assert codec.commands == before_values
    np.testing.assert_array_equal(codec.received_array, before_array)


def test_valid_frame_after_the_primer_is_accepted() -> None:
    codec = primed_plant_codec()
    assert codec.decode(_valid(counter=1)) == "HstValveCmd"
    assert codec.commands["valve_current_mA"] == pytest.approx(7.0)
    assert codec.decode(_valid(counter=3, current_raw=-2500)) == "HstValveCmd"  # one lost
    assert codec.commands["valve_current_mA"] == pytest.approx(-2.5)


def test_a_sender_that_jumps_is_accepted_again_from_its_next_frame() -> None:
    codec = primed_plant_codec()
    assert codec.decode(_valid(counter=9)) is None
    assert codec.decode(_valid(counter=10)) == "HstValveCmd"
    assert codec.counters.counter_jump == 1


def test_a_stale_frame_keeps_the_reference() -> None:
    codec = primed_plant_codec()
    for _ in range(3):
        assert codec.decode(_valid(counter=0)) is None
    assert codec.decode(_valid(counter=1)) == "HstValveCmd"
    assert codec.counters.stale_counter == 3


def test_an_out_of_range_frame_still_advances_the_counter() -> None:
    codec = primed_plant_codec()
    assert codec.decode(_valid(counter=1, current_raw=30000)) is None
    assert codec.decode(_valid(counter=1)) is None  # now a repeat
    assert codec.decode(_valid(counter=2)) == "HstValveCmd"
    assert codec.counters.out_of_range == 1 and codec.counters.stale_counter == 1


def test_reset_sequences_accepts_any_next_counter() -> None:
    codec = primed_plant_codec()
    codec.reset_sequences()
    assert codec.decode(_valid(counter=0)) == "HstValveCmd"


def test_max_counter_jump_is_configurable() -> None:
    strict = PlantCodec(MAPS["hst"], max_counter_jump=1)
    strict.decode(_valid(counter=0))
    assert strict.decode(_valid(counter=2)) is None
    lenient = PlantCodec(MAPS["hst"], max_counter_jump=8)
    lenient.decode(_valid(counter=0))
    assert lenient.decode(_valid(counter=8)) == "HstValveCmd"
    with pytest.raises(ValueError):
        PlantCodec(MAPS["hst"], max_counter_jump=0)


def test_counters_as_dict_adds_up() -> None:
    codec = primed_plant_codec()
    for make, _ in BAD_FRAMES.values():
        codec.decode(make())
    counts = codec.counters.as_dict()
    assert counts["received"] == 1 + len(BAD_FRAMES)
    assert counts["received"] == sum(counts[name] for name in codec.counters.RX_FIELDS)
    assert counts["rejected"] == counts["received"] - counts["accepted"] - counts["unknown_id"]


RX_IDS = {DBC.message(name).frame_id: name for name in MAPS["hst"].messages("commands")}


@st.composite
def any_frame(draw: st.DrawFn) -> can.Message:
    """Anything a bus can deliver, and frames close enough to valid to reach the deep checks."""
    kind = draw(st.sampled_from(["random", "random_fd", "near_valid", "flags"]))
    if kind == "near_valid":
        frame_id = draw(st.sampled_from(sorted(RX_IDS)))
        message = DBC.database.get_message_by_frame_id(frame_id)
        payload = bytearray(draw(st.binary(min_size=8, max_size=8)))
        if draw(st.booleans()):
            payload[0] = e2e_crc(payload, 0, e2e_data_id(message))
        return can.Message(arbitration_id=frame_id, is_extended_id=False, data=payload)
    extended = draw(st.booleans())
    frame_id = draw(st.integers(0, 0x1FFFFFFF if extended else 0x7FF))
    if kind == "random_fd":
        length = draw(st.sampled_from([0, 1, 8, 12, 16, 20, 24, 32, 48, 64]))
        data = draw(st.binary(min_size=length, max_size=length))
        return can.Message(arbitration_id=frame_id, is_extended_id=extended, is_fd=True, data=data)
    data = draw(st.binary(min_size=0, max_size=8))
    dlc = draw(st.one_of(st.none(), st.integers(0, 15)))
    return can.Message(
        arbitration_id=frame_id,
        is_extended_id=extended,
        is_remote_frame=kind == "flags" and draw(st.booleans()),
        is_error_frame=kind == "flags" and draw(st.booleans()),
        dlc=dlc,
        data=data,
    )


@settings(max_examples=300, deadline=None)
@given(st.lists(any_frame(), max_size=40))
def test_random_frames_never_raise_and_counters_add_up(frames: list[can.Message]) -> None:
    codec = PlantCodec(MAPS["hst"])
    for frame in frames:
        codec.decode(frame)
    counts = codec.counters
    assert counts.received == len(frames)
    # Whatever arrived, the commands stay inside their DBC ranges.
    for name, value in codec.commands.items():
        ref = MAPS["hst"].signals[name]
        assert ref.minimum <= value <= ref.maximum, name


def test_motorola_extended_layout_round_trips_with_an_8_bit_counter() -> None:
    dbc = load_dbc(FILES / "motorola_extended.dbc")
    signal_map = SignalMap.from_config(
        {
            "commands": {"valve_current_mA": "ValveCmdX.ValveCurrent"},
            "readings": {"speed_rad_s": "FeedbackX.Speed", "p_bar": "FeedbackX.PressureF"},
        },
        dbc,
    )
    plant_codec = PlantCodec(signal_map)
    controller = ControllerCodec(signal_map)
    for step in range(300):  # past 255: the 8-bit counter wraps
        (command,) = controller.encode_commands({"valve_current_mA": (step % 50) * 0.1})
        assert command.is_extended_id
        assert plant_codec.decode(command) == "ValveCmdX"
        (reading,) = plant_codec.encode_readings({"speed_rad_s": step * 0.5, "p_bar": 12.25})
        assert controller.decode(reading) == "FeedbackX"
    assert plant_codec.commands["valve_current_mA"] == pytest.approx(4.9)
    assert controller.readings["p_bar"] == 12.25
    assert controller.readings["speed_rad_s"] == pytest.approx(299 * 0.5)
    standard = can.Message(arbitration_id=command.arbitration_id, is_extended_id=False, data=command.data)
    assert plant_codec.decode(standard) is None
    assert plant_codec.counters.id_type_mismatch == 1
