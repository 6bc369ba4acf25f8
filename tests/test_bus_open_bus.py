"""hil_plant.bus.open_bus: a python-can bus from config, failures as BusError / ConfigError."""

from __future__ import annotations

import errno
import os
from pathlib import Path
from typing import Any

import can
import pytest

from hil_plant.bus.codec import ControllerCodec, PlantCodec
from hil_plant.bus.open_bus import BusConfig, interface_up, open_bus, open_bus_from_values
from hil_plant.bus.plant_maps import default_signal_map
from hil_plant.errors import BusError, ConfigError


def test_virtual_bus_carries_codec_frames_between_plant_and_controller() -> None:
    config = BusConfig.from_mapping({"interface": "virtual", "channel": "hil_plant_test_open_bus"})
    plant_bus = open_bus(config)
    controller_bus = open_bus(config)
    try:
        signal_map = default_signal_map("hst")
        plant_codec, controller = PlantCodec(signal_map), ControllerCodec(signal_map)
        for frame in controller.encode_commands({"valve_current_mA": 4.5}):
            controller_bus.send(frame)
        received = plant_bus.recv(timeout=0)  # the virtual bus delivers at send: no waiting
        assert received is not None
        assert plant_codec.decode(received) == "HstValveCmd"
        assert plant_codec.commands["valve_current_mA"] == pytest.approx(4.5)
    finally:
        plant_bus.shutdown()
        controller_bus.shutdown()


def test_from_mapping_reads_every_key() -> None:
    config = BusConfig.from_mapping(
        {
            "interface": "pcan",
            "channel": "PCAN_USBBUS1",
            "bitrate": 250000,
            "options": {"fd": False},
        },
        where="plant.bus",
    )
    assert config == BusConfig("pcan", "PCAN_USBBUS1", 250000, {"fd": False})
    overridden = config.with_overrides(interface="virtual", channel="x")
    assert (overridden.interface, overridden.channel, overridden.bitrate) == ("virtual", "x", 250000)


@pytest.mark.parametrize(
    ("config", "key_path"),
    [
        ({}, "plant.bus.interface"),
        ({"interface": ""}, "plant.bus.interface"),
        ({"interface": "virtual", "channel": 1.5}, "plant.bus.channel"),
        ({"interface": "virtual", "bitrate": "fast"}, "plant.bus.bitrate"),
        ({"interface": "virtual", "bitrate": -1}, "plant.bus.bitrate"),
        ({"interface": "virtual", "options": [1]}, "plant.bus.options"),
        ({"interface": "virtual", "speed": 1}, "plant.bus.speed"),
    ],
)
def test_bad_bus_config_names_the_key(config: dict[str, Any], key_path: str) -> None:
    with pytest.raises(ConfigError) as info:
        BusConfig.from_mapping(config, where="plant.bus")
    assert info.value.where == key_path


def test_unknown_interface_is_a_bus_error() -> None:
    with pytest.raises(BusError, match="unknown interface 'nosuch'"):
        open_bus_from_values("nosuch", "can0")


def test_backend_failure_is_a_bus_error(monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(**kwargs: Any) -> can.BusABC:
        raise can.CanInitializationError("no such device")

    monkeypatch.setattr(can, "Bus", refuse)
    with pytest.raises(BusError) as info:
        open_bus_from_values("socketcan", "vcan9")
    assert "cannot open socketcan bus on channel 'vcan9'" in str(info.value)
    assert "no such device" in str(info.value)
    assert isinstance(info.value.__cause__, can.CanInitializationError)


def test_options_and_bitrate_reach_can_bus(monkeypatch: pytest.MonkeyPatch) -> None:
    seen: dict[str, Any] = {}

    def record(**kwargs: Any) -> str:
        seen.update(kwargs)
        return "bus"

    monkeypatch.setattr(can, "Bus", record)
    assert open_bus_from_values("kvaser", 0, 500000, data_bitrate=None) == "bus"
    assert seen == {"interface": "kvaser", "channel": 0, "bitrate": 500000, "data_bitrate": None}


class _Opened(can.BusABC):
    """What a backend opened: records its shutdown."""

    def __init__(self) -> None:
        super().__init__(channel="vcan9")
        self.closed = False

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        raise can.CanOperationError("not for sending")

    def _recv_internal(self, timeout: float | None) -> tuple[None, bool]:
        return None, False

    def shutdown(self) -> None:
        self.closed = True
        super().shutdown()


class _Unclosable(_Opened):
    """A backend whose close fails as well (a socket on an interface torn down under it)."""

    def shutdown(self) -> None:
        super().shutdown()
        raise OSError(errno.EBADF, os.strerror(errno.EBADF))


def _down_vcan9(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, kind: type[_Opened]) -> list[_Opened]:
    """A vcan9 that sysfs says is down (``ip link add`` without ``ip link set up``), and a backend
    that opens ``kind``; the buses it opened, in order."""
    (tmp_path / "vcan9").mkdir()
    (tmp_path / "vcan9" / "flags").write_text("0x80\n")
    monkeypatch.setattr("hil_plant.bus.sysfs.SYSFS_NET", tmp_path)
    opened: list[_Opened] = []

    def backend(**kwargs: Any) -> can.BusABC:
        opened.append(kind())
        return opened[-1]

    monkeypatch.setattr(can, "Bus", backend)
    return opened


def test_a_down_interface_is_told_as_down_when_its_socket_will_not_close_either(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    opened = _down_vcan9(tmp_path, monkeypatch, _Unclosable)
    with pytest.raises(BusError) as info:
        open_bus_from_values("socketcan", "vcan9")
    assert "Network is down (ENETDOWN, errno 100)" in str(info.value)
    assert "Bad file descriptor" not in str(info.value)
    assert opened[0].closed


@pytest.mark.parametrize(("flags", "up"), [("0xc1\n", True), ("0x80\n", False), ("not hex\n", None)])
def test_interface_up_reads_the_flag_sysfs_has(tmp_path: Path, flags: str, up: bool | None) -> None:
    (tmp_path / "vcan9").mkdir()
    (tmp_path / "vcan9" / "flags").write_text(flags)
    assert interface_up("vcan9", tmp_path) is up
    assert interface_up("vcan8", tmp_path) is None  # no such interface
    assert interface_up(0, tmp_path) is None and interface_up("../etc", tmp_path) is None


def test_a_socketcan_interface_that_is_down_is_not_an_open_bus(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # ``ip link add`` without ``ip link set up``: the socket binds, every send would fail
    opened = _down_vcan9(tmp_path, monkeypatch, _Opened)
    with pytest.raises(BusError) as info:
        open_bus_from_values("socketcan", "vcan9")
    assert "cannot open socketcan bus on channel 'vcan9': Network is down (ENETDOWN, errno 100)" in str(
        info.value
    )
    assert "the interface exists but is down" in str(info.value)
    assert opened[0].closed
    (tmp_path / "vcan9" / "flags").write_text("0xc1\n")  # ip link set up vcan9
    assert open_bus_from_values("socketcan", "vcan9") is opened[1]
    assert not opened[1].closed
    opened[1].shutdown()
