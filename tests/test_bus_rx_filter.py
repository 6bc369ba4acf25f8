"""Receive filters on the plant's bus (bus.rx_filter): which IDs pass, where the filter runs, what
the summary says about what it kept away, and the setting itself."""

from __future__ import annotations

import dataclasses
import itertools
from pathlib import Path
from typing import Any

import can
import pytest

import hil_plant.bus.sysfs as sysfs_module
from hil_plant.bus.rx_filter import filter_place, receive_filters
from hil_plant.bus.sysfs import interface_counters
from hil_plant.bus.virtual import VirtualBus
from hil_plant.config import load_config, resolve_config
from hil_plant.errors import ConfigError
from hil_plant.runtime.clock import SimulatedClock
from hil_plant.runtime.loop import PlantLoop
from hil_plant.runtime.settings import BusConfig, LoopSettings

CONFIG = load_config(resolve_config("hst"))
_channels = itertools.count()


def test_filters_pass_each_id_with_either_length() -> None:
    filters = receive_filters([0x200, 0x100, 0x100])
    assert filters == [{"can_id": 0x100, "can_mask": 0x1FFFFFFF}, {"can_id": 0x200, "can_mask": 0x1FFFFFFF}]
    bus = VirtualBus(channel=f"hil_plant_test_rx_filter_{next(_channels)}", can_filters=filters)
    try:
        for frame_id, extended, passes in [(0x100, False, True), (0x100, True, True), (0x101, False, False)]:
            message = can.Message(arbitration_id=frame_id, is_extended_id=extended)
            assert bus._matches_filters(message) is passes
    finally:
        bus.shutdown()


def test_the_setting_and_its_errors() -> None:
    assert LoopSettings.from_config(CONFIG).rx_filter == "plant_ids"
    config = dataclasses.replace(CONFIG, bus={**CONFIG.bus, "rx_filter": "all"})
    assert LoopSettings.from_config(config).rx_filter == "all"
    config = dataclasses.replace(CONFIG, bus={**CONFIG.bus, "rx_filter": "some"})
    with pytest.raises(ConfigError, match=r"bus\.rx_filter"):
        LoopSettings.from_config(config)


def test_filter_place() -> None:
    bus = VirtualBus(channel=f"hil_plant_test_rx_filter_{next(_channels)}")
    stock = can.Bus(interface="virtual", channel=f"hil_plant_test_rx_filter_{next(_channels)}")
    try:
        assert filter_place(bus) == "virtual"
        assert filter_place(stock) is None
    finally:
        bus.shutdown()
        stock.shutdown()


class KernelFilteredBus(can.BusABC):
    """Stands in for python-can's SocketCAN bus: filters said to run in the kernel."""

    def __init__(self, accept: bool = True) -> None:
        self.accept = accept
        self._is_filtered = False
        self.filter_calls: list[Any] = []
        super().__init__(channel="vcan9")

    def _apply_filters(self, filters: Any) -> None:
        self.filter_calls.append(filters)
        self._is_filtered = bool(filters) and self.accept

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        pass

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        return None, self._is_filtered


KernelFilteredBus.__module__ = "can.interfaces.socketcan.stand_in"


def _statistics(root: Path, **values: int) -> None:
    folder = root / "vcan9" / "statistics"
    folder.mkdir(parents=True, exist_ok=True)
    for name, value in values.items():
        (folder / name).write_text(f"{value}\n", encoding="ascii")


@pytest.mark.parametrize("accept", [True, False])
def test_kernel_filter_and_interface_counters(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, accept: bool
) -> None:
    monkeypatch.setattr(sysfs_module, "SYSFS_NET", tmp_path)
    _statistics(tmp_path, rx_packets=100, rx_dropped=1, tx_packets=7)
    settings = dataclasses.replace(
        LoopSettings.from_config(CONFIG), bus=BusConfig(interface="socketcan", channel="vcan9")
    )
    bus = KernelFilteredBus(accept=accept)
    bus.filter_calls.clear()  # BusABC's own set_filters(None) at construction
    loop = PlantLoop(CONFIG, bus, SimulatedClock(), settings=settings)
    loop.run(max_frames=3)
    _statistics(tmp_path, rx_packets=5100, rx_dropped=1, tx_packets=10)
    summary = loop.close()["bus"]["rx_filter"]
    bus.shutdown()
    expected_ids = sorted(frame_id for frame_id, _ in loop.codec.rx_frame_ids().values())
    assert bus.filter_calls[0] == receive_filters(expected_ids)
    assert summary["ids"] == [f"0x{i:X}" for i in expected_ids]
    assert summary["filtered_frames"] is None  # the kernel drops them unseen
    assert summary["interface"] == {"rx_packets": 5000, "rx_dropped": 0, "tx_packets": 3}
    if accept:
        assert summary["applied_in"] == "kernel"
    else:  # refused by the kernel: no software filter left behind either
        assert summary["applied_in"] is None
        assert bus.filter_calls[-1] is None
    assert interface_counters("no/such") is None
    assert interface_counters("vcan9", root=tmp_path / "elsewhere") is None


def test_rx_filter_all_sets_no_filter() -> None:
    settings = dataclasses.replace(LoopSettings.from_config(CONFIG), rx_filter="all")
    bus = VirtualBus(channel=f"hil_plant_test_rx_filter_{next(_channels)}")
    try:
        loop = PlantLoop(CONFIG, bus, SimulatedClock(), settings=settings)
        loop.run(max_frames=2)
        summary = loop.close()["bus"]["rx_filter"]
        assert bus.filters is None
        assert summary["mode"] == "all" and summary["ids"] == [] and summary["applied_in"] is None
        assert summary["filtered_frames"] == 0
    finally:
        bus.shutdown()
