"""The ``bus`` section of the plant configs (LoopSettings) and the live status line."""

from __future__ import annotations

import dataclasses
import io
from pathlib import Path

import pytest

from hil_plant.bus.plant_maps import default_signal_map_config
from hil_plant.config import PlantConfig, load_config, resolve_config
from hil_plant.errors import ConfigError, DbcError
from hil_plant.runtime.settings import LoopSettings
from hil_plant.runtime.status import StatusLine


@pytest.mark.parametrize("plant", ["hst", "cylinder", "mts_press"])
def test_shipped_configs_carry_the_default_signal_map(plant: str) -> None:
    config = load_config(resolve_config(plant))
    assert config.bus["signals"] == default_signal_map_config(plant)
    settings = LoopSettings.from_config(config)
    assert settings.bus.interface == "virtual"
    assert settings.bus.channel == "hil_plant"
    assert settings.rx_timeout_cycles == 3
    command = {"hst": "valve_current_mA", "cylinder": "valve_cmd_pct", "mts_press": "position_cmd_mm"}[plant]
    assert dict(settings.safe_values) == {command: 0.0}
    assert len(settings.supervised_messages) == 1


def with_bus(bus: dict[str, object]) -> PlantConfig:
    return dataclasses.replace(load_config(resolve_config("hst")), bus=bus, path="test.yaml")


def test_defaults_without_a_bus_section() -> None:
    settings = LoopSettings.from_config(with_bus({}))
    assert settings.bus.interface == "virtual" and settings.bus.channel == "hil_plant"
    assert settings.signal_map.messages("commands")[0] == "HstValveCmd"
    socketcan = LoopSettings.from_config(with_bus({"interface": "socketcan"}))
    assert socketcan.bus.channel == "vcan0"


@pytest.mark.parametrize(
    ("bus", "where"),
    [
        ({"rx_timeout_cycles": 0}, "bus.rx_timeout_cycles"),
        ({"rx_timeout_cycles": "3"}, "bus.rx_timeout_cycles"),
        ({"safe_values": {"load_resistance_Nsm5": 1e9}}, "bus.safe_values.load_resistance_Nsm5"),
        ({"safe_values": {"valve_current_mA": "x"}}, "bus.safe_values.valve_current_mA"),
        ({"interface": 5}, "bus.interface"),
        ({"bitrate": -1}, "bus.bitrate"),
        ({"nope": 1}, "bus.nope"),
        ({"on_loss": "retry"}, "bus.on_loss"),
        ({"reconnect": 5}, "bus.reconnect"),
        ({"reconnect": {"backoff_s": 1}}, "bus.reconnect.backoff_s"),
        ({"reconnect": {"initial_backoff_s": 0}}, "bus.reconnect.initial_backoff_s"),
        ({"reconnect": {"initial_backoff_s": float("nan")}}, "bus.reconnect.initial_backoff_s"),
        ({"reconnect": {"factor": 0.5}}, "bus.reconnect.factor"),
        ({"reconnect": {"max_backoff_s": "soon"}}, "bus.reconnect.max_backoff_s"),
        ({"reconnect": {"initial_backoff_s": 2, "max_backoff_s": 1}}, "bus.reconnect.max_backoff_s"),
        ({"reconnect": {"max_attempts": -1}}, "bus.reconnect.max_attempts"),
        ({"reconnect": {"max_attempts": 2.5}}, "bus.reconnect.max_attempts"),
        ({"loss_timeout_s": 0}, "bus.loss_timeout_s"),
        (
            {"signals": {"commands": {"valve_current_mA": "nonsense"}}},
            "bus.signals.commands.valve_current_mA",
        ),
    ],
)
def test_bad_bus_sections_name_the_file_and_key_path(bus: dict[str, object], where: str) -> None:
    with pytest.raises(ConfigError) as caught:
        LoopSettings.from_config(with_bus(bus))
    assert str(caught.value).startswith(f"test.yaml: {where}")


def test_dbc_path_is_relative_to_the_config(tmp_path: Path) -> None:
    config = dataclasses.replace(
        load_config(resolve_config("hst")), bus={"dbc": "missing.dbc"}, path=str(tmp_path / "c.yaml")
    )
    with pytest.raises(DbcError) as caught:
        LoopSettings.from_config(config)
    assert str(tmp_path / "missing.dbc") in str(caught.value)


class FakeClock:
    def __init__(self) -> None:
        self.now_s = 0.0

    def __call__(self) -> float:
        return self.now_s


def test_status_line_rewrites_one_line_at_most_every_interval() -> None:
    stream = io.StringIO()
    clock = FakeClock()
    line = StatusLine(stream, interval_s=0.25, enabled=True, now_s=clock)
    calls: list[int] = []

    def text() -> str:
        calls.append(1)
        return f"status {len(calls)}"

    for step in range(100):  # one second in 10 ms steps
        clock.now_s = step * 0.01
        line.tick(text)
    line.close()
    assert len(calls) == 3  # at 0.25, 0.5 and 0.75 s (1.0 s is not reached)
    output = stream.getvalue()
    assert output.startswith("\rstatus 1\x1b[K")
    assert output.endswith("\n")


def test_status_line_is_silent_off_a_terminal() -> None:
    stream = io.StringIO()  # not a TTY
    line = StatusLine(stream)
    assert not line.enabled
    line.tick(lambda: "never")
    line.close()
    assert stream.getvalue() == ""
