"""The ``bus`` section of a plant config, as the plant loop reads it.

::

    bus:
      interface: virtual          # python-can interface; `hil-plant run --interface` overrides
      channel: hil_plant          # optional; default per interface (virtual: hil_plant,
                                  # socketcan: vcan0); `--channel` overrides
      bitrate: 500000             # bit/s, for interfaces that set it (not virtual, not socketcan)
      options: {}                 # extra keyword arguments for can.Bus
      rx_timeout_cycles: 3        # command cycles without a valid command -> safe state
      rx_filter: plant_ids        # receive filter on the plant's bus: plant_ids | all (below)
      safe_values:                # supervised command -> its safe value (default 0 for each)
        valve_current_mA: 0.0
      on_loss: continue           # every bus call failing for loss_timeout_s: the bus is lost;
                                  # stop | continue | reconnect (below)
      loss_timeout_s: 1.0
      reconnect:                  # on_loss: reconnect: open the bus again, with backoff
        initial_backoff_s: 0.1    # first attempt this long after the loss
        factor: 2.0               # each failed attempt multiplies the wait by this...
        max_backoff_s: 5.0        # ...up to this
        max_attempts: 0           # per loss; 0: no limit (else the run stops, exit 3)
      dbc: null                   # DBC file, relative to the config's folder; default dbc/hil_plant.dbc
      signals:                    # canonical name -> Message.Signal (hil_plant.bus.signal_map);
        commands: {...}           # default: the plant's map in hil_plant.bus.plant_maps
        readings: {...}
        setpoints: {...}

Supervised commands are the model inputs carried by messages the ``Controller`` node sends (the
valve command); test-bench messages (load setpoint, run/pause/reset, fault triggers) are not
supervised: a bench that sends nothing leaves the plant where it is.

While the bus is lost the supervised commands take their safe values and the plant says Safe,
whatever ``on_loss`` says: ``stop`` ends the run (``hil-plant run`` exits 3); ``continue`` keeps
calling the same bus and resumes when a call works again (a transient failure; a SocketCAN socket
whose interface was deleted never works again); ``reconnect`` stops using the lost bus and opens it
anew on the backoff schedule, without holding up the loop (``hil_plant.runtime.link``).

``rx_filter: plant_ids`` (the default) sets receive filters (python-can ``can_filters``) on the
plant's bus for exactly the IDs of the messages the plant receives (either ID length, so a command
sent with the wrong ID length still arrives and is counted as ``id_type_mismatch``): on SocketCAN
the kernel drops every other frame before it reaches Python, on the virtual bus python-can's filter
does. A babbling node on other IDs then costs the loop nothing, but its frames are not counted by
the plant's codec (``unknown_id`` stays 0): the summary says what was filtered where the bus can tell
(``bus.rx_filter``: frames filtered on the virtual bus; the interface's own counters on SocketCAN).
``rx_filter: all`` sets no filter: every frame on the bus is decoded and counted, unknown IDs
included (to find a controller that sends on the wrong ID, or to fuzz the decode path).

Every error names the config file and the key path, e.g.
``error: configs/x.yaml: bus.rx_timeout_cycles: 0 is outside [1, 1000000]``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hil_plant.bus.dbc import Dbc, load_dbc
from hil_plant.bus.open_bus import DEFAULT_BITRATE_BIT_S, BusConfig
from hil_plant.bus.plant_maps import default_signal_map_config
from hil_plant.bus.signal_map import SignalMap
from hil_plant.config import BUS_RECONNECT_KEYS, BUS_SECTION_KEYS, PlantConfig
from hil_plant.errors import ConfigError
from hil_plant.yaml_io import Section, as_number

__all__ = [
    "BUS_SECTION_KEYS",
    "CONTROLLER_NODE",
    "DEFAULT_CHANNELS",
    "DEFAULT_RX_TIMEOUT_CYCLES",
    "LoopSettings",
    "ReconnectSettings",
    "default_channel",
]

#: What the loop does when the bus is lost: stop the run (and say so), keep counting errors on the
#: same bus, or open the bus again with backoff.
ON_LOSS_CHOICES = ("stop", "continue", "reconnect")
# The key names live in hil_plant.config, which checks them at load for every command.
RECONNECT_KEYS = BUS_RECONNECT_KEYS
DEFAULT_LOSS_TIMEOUT_S = 1.0
# Keep running by default (the plant goes to its safe state and every failed call is counted);
# a bench that wants the run to end when its bus disappears sets stop.
DEFAULT_ON_LOSS = "continue"
DEFAULT_RX_TIMEOUT_CYCLES = 3
#: Receive filter on the plant's bus: only the IDs the plant receives, or none (module docstring).
RX_FILTER_CHOICES = ("plant_ids", "all")
DEFAULT_RX_FILTER = "plant_ids"
DEFAULT_INTERFACE = "virtual"
#: Channel used when neither the config (for the chosen interface) nor the CLI names one.
DEFAULT_CHANNELS: dict[str, str] = {"virtual": "hil_plant", "socketcan": "vcan0"}
#: The DBC node whose command messages the RX-timeout supervision watches.
CONTROLLER_NODE = "Controller"


def default_channel(interface: str) -> str | None:
    return DEFAULT_CHANNELS.get(interface)


@dataclass(frozen=True)
class ReconnectSettings:
    """``bus.reconnect``: when to try opening a lost bus again (``on_loss: reconnect``)."""

    initial_backoff_s: float = 0.1
    factor: float = 2.0
    max_backoff_s: float = 5.0
    # attempts per loss; 0: no limit
    max_attempts: int = 0

    def backoff_s(self, failed_attempts: int) -> float:
        """The wait before the next attempt after ``failed_attempts`` failed ones of this loss."""
        initial, factor, longest = self.initial_backoff_s, self.factor, self.max_backoff_s
        if failed_attempts <= 0 or factor == 1.0:
            return min(initial, longest)
        if failed_attempts >= math.log(longest / initial) / math.log(factor):
            return longest  # (and no float overflow after many attempts)
        return min(initial * factor**failed_attempts, longest)

    @classmethod
    def from_section(cls, section: Section) -> ReconnectSettings:
        section.check_keys(RECONNECT_KEYS)
        defaults = cls()
        initial = section.number("initial_backoff_s", defaults.initial_backoff_s, low=0.001, high=3600.0)
        factor = section.number("factor", defaults.factor, low=1.0, high=100.0)
        max_backoff = section.number(
            "max_backoff_s", max(defaults.max_backoff_s, initial), low=0.001, high=3600.0
        )
        if max_backoff < initial:
            raise section.error(
                "max_backoff_s", f"{max_backoff:g} is less than initial_backoff_s ({initial:g})"
            )
        max_attempts = section.integer("max_attempts", defaults.max_attempts, low=0, high=1_000_000)
        return cls(initial, factor, max_backoff, max_attempts)

    def as_dict(self) -> dict[str, Any]:
        return {
            "initial_backoff_s": self.initial_backoff_s,
            "factor": self.factor,
            "max_backoff_s": self.max_backoff_s,
            "max_attempts": self.max_attempts,
        }


@dataclass(frozen=True)
class LoopSettings:
    """What the plant loop takes from the ``bus`` section (module docstring)."""

    bus: BusConfig
    signal_map: SignalMap
    rx_timeout_cycles: int = DEFAULT_RX_TIMEOUT_CYCLES
    # supervised command (model input) -> value while the command is overdue
    safe_values: Mapping[str, float] = field(default_factory=dict)
    # messages the supervision watches (those the controller node sends)
    supervised_messages: tuple[str, ...] = ()
    on_loss: str = DEFAULT_ON_LOSS
    loss_timeout_s: float = DEFAULT_LOSS_TIMEOUT_S
    reconnect: ReconnectSettings = field(default_factory=ReconnectSettings)
    rx_filter: str = DEFAULT_RX_FILTER

    @classmethod
    def from_config(cls, config: PlantConfig) -> LoopSettings:
        """Read and check ``config.bus``; errors name ``config.path`` and the key path."""
        file = config.path
        section = Section(config.bus, file, "bus")
        section.check_keys(BUS_SECTION_KEYS)
        data = section.data
        bus_values: dict[str, Any] = {
            key: data[key] for key in ("interface", "channel", "bitrate", "options") if key in data
        }
        bus_values.setdefault("interface", DEFAULT_INTERFACE)
        bus_values.setdefault("bitrate", DEFAULT_BITRATE_BIT_S)
        try:
            bus = BusConfig.from_mapping(bus_values, where="bus")
        except ConfigError as err:
            raise ConfigError(file, f"{err.where}: {err.what}") from None
        if bus.channel is None and default_channel(bus.interface) is not None:
            bus = BusConfig(bus.interface, default_channel(bus.interface), bus.bitrate, bus.options)
        rx_timeout_cycles = section.integer(
            "rx_timeout_cycles", DEFAULT_RX_TIMEOUT_CYCLES, low=1, high=1_000_000
        )
        dbc = _load_section_dbc(section, file, config.rig.dbc)
        map_config = data.get("signals")
        if map_config is None:
            map_config = default_signal_map_config(config.rig.name)
        try:
            signal_map = SignalMap.from_config(map_config, dbc, where="bus.signals")
        except ConfigError as err:
            raise ConfigError(file, f"{err.where}: {err.what}") from None
        supervised_messages = tuple(
            name
            for name in signal_map.messages("commands")
            if CONTROLLER_NODE in signal_map.dbc.message(name).senders
        )
        supervised_inputs = [
            ref.canonical_name
            for name in supervised_messages
            for ref in signal_map.signals_of_message(name)
            if ref.canonical_name in config.model.input_names
        ]
        safe_values = _parse_safe_values(section, file, config, supervised_inputs)
        return cls(
            bus=bus,
            signal_map=signal_map,
            rx_timeout_cycles=rx_timeout_cycles,
            safe_values=safe_values,
            supervised_messages=supervised_messages,
            on_loss=section.string("on_loss", DEFAULT_ON_LOSS, choices=ON_LOSS_CHOICES),
            loss_timeout_s=section.number("loss_timeout_s", DEFAULT_LOSS_TIMEOUT_S, low=0.01, high=3600.0),
            reconnect=ReconnectSettings.from_section(section.section("reconnect")),
            rx_filter=section.string("rx_filter", DEFAULT_RX_FILTER, choices=RX_FILTER_CHOICES),
        )


def _load_section_dbc(section: Section, file: str, rig_dbc: str | None) -> Dbc:
    """The config's ``bus.dbc``, else the rig's own DBC, else the shipped one."""
    raw = section.data.get("dbc")
    if raw is None:
        return load_dbc(rig_dbc)
    if not isinstance(raw, str) or not raw:
        raise section.error("dbc", f"must be a path to a DBC file, got {raw!r}")
    path = Path(raw)
    if not path.is_absolute():
        path = Path(file).resolve().parent / path
    return load_dbc(path)


def _parse_safe_values(
    section: Section, file: str, config: PlantConfig, supervised_inputs: list[str]
) -> dict[str, float]:
    values = dict.fromkeys(supervised_inputs, 0.0)
    raw = section.section("safe_values")
    raw.check_keys(set(supervised_inputs))
    model = config.model
    for name in supervised_inputs:
        if name in raw.data:
            low, high = model.input_limits[model.input_names.index(name)]
            values[name] = as_number(raw.data[name], raw.error, name, low, high)
    for name, value in values.items():
        low, high = model.input_limits[model.input_names.index(name)]
        if not low <= value <= high:
            raise ConfigError(file, f"bus.safe_values.{name}: {value:g} is outside [{low:g}, {high:g}]")
    return values


def describe_bus(settings: LoopSettings) -> dict[str, Any]:
    """JSON-ready description of the bus the loop will open."""
    bus = settings.bus
    return {
        "interface": bus.interface,
        "channel": bus.channel,
        "bitrate": bus.bitrate,
        "rx_timeout_cycles": settings.rx_timeout_cycles,
        "supervised_messages": list(settings.supervised_messages),
        "safe_values": dict(settings.safe_values),
        "loss_timeout_s": settings.loss_timeout_s,
        "reconnect": settings.reconnect.as_dict(),
        "rx_filter": settings.rx_filter,
    }
