"""Open a python-can bus from config or CLI values, with one clear error when it fails.

Config shape (the ``bus`` section of a plant config; CLI ``--interface``/``--channel``/``--bitrate``
override the first three)::

    bus:
      interface: socketcan        # a python-can interface: virtual, socketcan, pcan, vector...
      channel: vcan0
      bitrate: 500000             # bit/s; ignored by virtual and socketcan (the link sets it)
      options:                    # passed to can.Bus unchanged, e.g. for pcan or vector
        receive_own_messages: false

``interface: virtual`` opens ``hil_plant.bus.virtual.VirtualBus``, python-can's virtual bus with a
faster send and drain (on python-can's channels). Only the chosen backend is imported (python-can
loads backends lazily), so a missing vendor driver breaks only the bus that needs it. Every failure
to open is re-raised as ``BusError`` naming the interface and channel; a malformed config entry is a
``ConfigError`` naming its key path.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import can

from hil_plant.bus.sysfs import interface_folder
from hil_plant.bus.virtual import VirtualBus
from hil_plant.errors import BusError, ConfigError
from hil_plant.suggest import hint

DEFAULT_BITRATE_BIT_S = 500_000
_CONFIG_KEYS = frozenset(("interface", "channel", "bitrate", "options"))
_IFF_UP = 0x1  # linux/if.h: the interface is administratively up


@dataclass(frozen=True)
class BusConfig:
    """What it takes to open one CAN bus."""

    interface: str
    channel: str | int | None = None
    bitrate: int | None = DEFAULT_BITRATE_BIT_S
    options: Mapping[str, Any] = field(default_factory=dict)

    @classmethod
    def from_mapping(cls, config: Mapping[str, Any], where: str = "bus") -> BusConfig:
        """Read a ``bus`` config section; unknown keys and wrong types are ``ConfigError``."""
        if not isinstance(config, Mapping):
            raise ConfigError(where, "expected a mapping with interface, channel, bitrate, options")
        unknown = sorted(str(k) for k in set(config) - _CONFIG_KEYS)
        if unknown:
            raise ConfigError(f"{where}.{unknown[0]}", f"unknown key ({hint(unknown[0], _CONFIG_KEYS)})")
        interface = config.get("interface")
        if not isinstance(interface, str) or not interface:
            raise ConfigError(f"{where}.interface", "expected a python-can interface name")
        channel = config.get("channel")
        if channel is not None and (isinstance(channel, bool) or not isinstance(channel, str | int)):
            raise ConfigError(f"{where}.channel", "expected a channel name or number")
        bitrate = config.get("bitrate", DEFAULT_BITRATE_BIT_S)
        if bitrate is not None and (
            isinstance(bitrate, bool) or not isinstance(bitrate, int) or bitrate <= 0
        ):
            raise ConfigError(f"{where}.bitrate", "expected a positive integer in bit/s")
        options = config.get("options") or {}
        if not isinstance(options, Mapping) or not all(isinstance(k, str) for k in options):
            raise ConfigError(f"{where}.options", "expected a mapping of keyword arguments")
        return cls(interface=interface, channel=channel, bitrate=bitrate, options=dict(options))

    def with_overrides(
        self,
        interface: str | None = None,
        channel: str | int | None = None,
        bitrate: int | None = None,
    ) -> BusConfig:
        """This config with the CLI's values where given."""
        return BusConfig(
            interface=interface or self.interface,
            channel=channel if channel is not None else self.channel,
            bitrate=bitrate if bitrate is not None else self.bitrate,
            options=self.options,
        )


def shutdown_quietly(bus: can.BusABC) -> None:
    """Shut ``bus`` down; a bus that cannot even be closed is gone already (and the error that
    brought it down is the one to tell, not its close's)."""
    with contextlib.suppress(Exception):
        bus.shutdown()


def open_bus(config: BusConfig) -> can.BusABC:
    """Open the bus ``config`` describes; ``BusError`` if python-can cannot."""
    where = f"{config.interface} bus on channel {config.channel!r}"
    if config.interface not in can.VALID_INTERFACES:
        known = ", ".join(sorted(can.VALID_INTERFACES))
        raise BusError(f"unknown interface {config.interface!r} (python-can knows: {known})")
    kwargs: dict[str, Any] = dict(config.options)
    if config.bitrate is not None:
        kwargs.setdefault("bitrate", config.bitrate)
    try:
        if config.interface == "virtual":
            # python-can's virtual bus with a faster send and drain (hil_plant.bus.virtual).
            return VirtualBus(channel=config.channel, **kwargs)
        bus = can.Bus(interface=config.interface, channel=config.channel, **kwargs)
        if config.interface == "socketcan" and interface_up(config.channel) is False:
            # a socket binds to an interface that is down, and every send then fails: a bus opened
            # between ``ip link add`` and ``ip link set up`` is not a bus back (a reconnect would
            # say so and lose it again a second later)
            shutdown_quietly(bus)  # the reason is the interface's state, not its close
            raise OSError(errno.ENETDOWN, os.strerror(errno.ENETDOWN))
        return bus
    except Exception as err:  # backends raise CanError, OSError, ImportError, TypeError, ValueError
        what = " ".join(str(err).split()) or type(err).__name__
        number = _errno_of(err)
        if number is not None:
            name = errno.errorcode.get(number, "?")
            what = f"{os.strerror(number)} ({name}, errno {number})"
        if config.interface == "socketcan":
            cause = _SOCKETCAN_CAUSES.get(number or 0)
            what = f"{what}: {cause}" if cause else what
            raise BusError(
                f"cannot open {where}: {what}", advice=socketcan_advice(str(config.channel))
            ) from err
        raise BusError(f"cannot open {where}: {what}") from err


def interface_up(channel: object, root: Path | None = None) -> bool | None:
    """Whether the network interface ``channel`` is up (IFF_UP in its sysfs ``flags``, under ``root``
    as ``interface_folder`` has it), or ``None`` where there is none to read (another OS, a number)."""
    folder = interface_folder(channel, root)
    if folder is None:
        return None
    try:
        flags = int((folder / "flags").read_text(encoding="ascii"), 16)
    except (OSError, ValueError):
        return None
    return bool(flags & _IFF_UP)


def _errno_of(err: BaseException) -> int | None:
    """The errno behind a backend's error: its own, its cause's, or ``[Errno N]`` in its text."""
    seen: BaseException | None = err
    while seen is not None:
        for value in (getattr(seen, "errno", None), getattr(seen, "error_code", None)):
            if isinstance(value, int) and value > 0:
                return value
        match = re.search(r"\[Errno (\d+)\]|\[Error Code (\d+)\]", str(seen))
        if match:
            return int(match.group(1) or match.group(2))
        seen = seen.__cause__ or seen.__context__
    return None


#: errno -> what it means for a SocketCAN channel
_SOCKETCAN_CAUSES: dict[int, str] = {
    errno.ENODEV: "there is no interface of that name",
    errno.EAFNOSUPPORT: "this kernel offers no SocketCAN (the can module is not loaded, or a container)",
    errno.ENETDOWN: "the interface exists but is down",
    errno.EPERM: "not permitted",
    errno.EACCES: "not permitted",
}


def socketcan_advice(channel: str) -> str:
    """The lines to try after a SocketCAN open failed: see what exists, create a vcan, bring it up."""
    virtual = channel if channel.startswith("vcan") else "vcan0"
    lines = [
        "try:",
        "    ip link show                    # which CAN interfaces exist, and whether they are UP",
        "    sudo modprobe vcan              # the kernel's virtual CAN module",
        f"    sudo ip link add dev {virtual} type vcan",
        f"    sudo ip link set up {virtual}",
    ]
    if not channel.startswith("vcan"):
        lines.append(f"or, for a real adapter: sudo ip link set {channel} up type can bitrate 500000")
    return "\n".join(lines)


def open_bus_from_values(
    interface: str,
    channel: str | int | None = None,
    bitrate: int | None = DEFAULT_BITRATE_BIT_S,
    **options: Any,
) -> can.BusABC:
    """``open_bus`` from plain values, e.g. CLI arguments; extra keywords go to ``can.Bus``."""
    return open_bus(BusConfig(interface=interface, channel=channel, bitrate=bitrate, options=options))
