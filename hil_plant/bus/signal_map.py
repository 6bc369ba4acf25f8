"""Which DBC signal carries which canonical hil_plant signal, checked against the loaded DBC.

A plant config maps canonical names (``valve_current_mA``, ``p_a_bar``, ...) to DBC signals,
grouped by who sends them, as seen from the plant::

    commands:            # frames the plant receives (controller and test bench -> plant)
      valve_current_mA: HstValveCmd.ValveCurrent
      load_resistance_Nsm5: HstLoadSetpoint.LoadResistance
    readings:            # frames the plant sends (plant -> controller and test bench)
      speed_rad_s: HstFeedbackFast.Speed
      angle_rad: {signal: HstFeedbackSlow.ShaftAngle, wrap_period: 6.283185307179586}
    setpoints:           # optional: test bench -> controller; the plant ignores these frames
      speed_setpoint_rad_s: HstSetpoint.SpeedSetpoint
    e2e:                 # optional, these are the defaults
      crc_signal: Crc              # in every message that has a signal of this name
      counter_signal: AliveCounter
      max_counter_jump: 2          # accept a counter that skips at most one frame

A value is either ``"Message.Signal"`` or a mapping with ``signal`` and an optional
``wrap_period`` (the sender reduces the value modulo that period into the DBC range instead of
clamping it: a shaft angle). Every message that carries a mapped signal is either received or sent
as a whole; signals of a mapped message that no canonical name maps (reserved bits) are sent at
their DBC start value. A message with a signal named ``crc_signal``/``counter_signal`` is E2E
protected as ``hil_plant.bus.e2e`` describes; set either to ``null`` to turn it off.

A mapped signal that the DBC lacks raises ``DbcError("<dbc file>", "<key path>: <what>")``; a
malformed entry raises ``ConfigError("<key path>", "<what>")``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from cantools.database.can import Message, Signal

from hil_plant.bus.dbc import Dbc, e2e_data_id
from hil_plant.errors import ConfigError, DbcError
from hil_plant.suggest import hint

#: The roles a mapped message can have, as seen from the plant.
ROLES: tuple[str, ...] = ("commands", "readings", "setpoints")
_CONFIG_KEYS = frozenset((*ROLES, "e2e"))
_E2E_KEYS = frozenset(("crc_signal", "counter_signal", "max_counter_jump"))

DEFAULT_CRC_SIGNAL = "Crc"
DEFAULT_COUNTER_SIGNAL = "AliveCounter"
#: One lost frame is tolerated: a controller that skips a cycle under load is not a fault, and the
#: RX-timeout supervision catches longer gaps.
DEFAULT_MAX_COUNTER_JUMP = 2


@dataclass(frozen=True)
class E2EConfig:
    """Names of the E2E signals and the receiver's counter tolerance."""

    crc_signal: str | None = DEFAULT_CRC_SIGNAL
    counter_signal: str | None = DEFAULT_COUNTER_SIGNAL
    max_counter_jump: int = DEFAULT_MAX_COUNTER_JUMP


@dataclass(frozen=True)
class SignalRef:
    """One canonical signal and the DBC signal that carries it, with the DBC's scaling and range."""

    canonical_name: str
    role: str
    message_name: str
    signal_name: str
    unit: str
    minimum: float
    maximum: float
    scale: float
    offset: float
    is_float: bool
    wrap_period: float | None = None

    @property
    def dbc_name(self) -> str:
        return f"{self.message_name}.{self.signal_name}"

    @property
    def lsb(self) -> float:
        """One step of the raw value in physical units (0 for IEEE float signals)."""
        return 0.0 if self.is_float else abs(self.scale)


@dataclass(frozen=True)
class E2ELayout:
    """Where a message carries its E2E fields (``None``: the message lacks that field)."""

    crc_signal: str | None
    crc_byte_index: int | None
    counter_signal: str | None
    counter_modulo: int
    data_id: int


@dataclass(frozen=True)
class SignalMap:
    """Canonical names <-> DBC signals of one plant, validated against one loaded DBC."""

    dbc: Dbc
    signals: Mapping[str, SignalRef]
    message_roles: Mapping[str, str]
    e2e: E2EConfig
    e2e_layouts: Mapping[str, E2ELayout] = field(default_factory=dict)
    where: str = ""

    def names(self, role: str) -> tuple[str, ...]:
        """Canonical names of ``role`` in config order."""
        return tuple(name for name, ref in self.signals.items() if ref.role == role)

    def messages(self, role: str) -> tuple[str, ...]:
        """Names of the messages of ``role``, in order of first mapping."""
        return tuple(name for name, message_role in self.message_roles.items() if message_role == role)

    def signals_of_message(self, message_name: str) -> tuple[SignalRef, ...]:
        return tuple(ref for ref in self.signals.values() if ref.message_name == message_name)

    def canonical_name_of(self, message_name: str, signal_name: str) -> str | None:
        for ref in self.signals.values():
            if ref.message_name == message_name and ref.signal_name == signal_name:
                return ref.canonical_name
        return None

    @classmethod
    def from_config(cls, config: Mapping[str, Any], dbc: Dbc, where: str = "bus") -> SignalMap:
        """Build and validate a map from a config mapping (see the module docstring)."""
        return _build(config, dbc, where)


def _key_path(where: str, *parts: str) -> str:
    return ".".join(p for p in (where, *parts) if p)


def _parse_e2e(raw: Any, where: str) -> E2EConfig:
    path = _key_path(where, "e2e")
    if raw is None:
        return E2EConfig()
    if not isinstance(raw, Mapping):
        raise ConfigError(path, "expected a mapping of crc_signal, counter_signal, max_counter_jump")
    unknown = sorted(set(raw) - _E2E_KEYS)
    if unknown:
        raise ConfigError(
            _key_path(path, str(unknown[0])), f"unknown key ({hint(str(unknown[0]), _E2E_KEYS)})"
        )
    names: dict[str, str | None] = {}
    for key, default in (
        ("crc_signal", DEFAULT_CRC_SIGNAL),
        ("counter_signal", DEFAULT_COUNTER_SIGNAL),
    ):
        value = raw.get(key, default)
        if value is not None and (not isinstance(value, str) or not value):
            raise ConfigError(_key_path(path, key), "expected a signal name or null")
        names[key] = value
    jump = raw.get("max_counter_jump", DEFAULT_MAX_COUNTER_JUMP)
    if isinstance(jump, bool) or not isinstance(jump, int) or jump < 1:
        raise ConfigError(_key_path(path, "max_counter_jump"), "expected an integer >= 1")
    return E2EConfig(
        crc_signal=names["crc_signal"],
        counter_signal=names["counter_signal"],
        max_counter_jump=jump,
    )


def _parse_entry(value: Any, path: str) -> tuple[str, str, float | None, str]:
    """(message, signal, wrap period, key path of the signal name) of one map entry."""
    wrap_period: float | None = None
    if isinstance(value, Mapping):
        unknown = sorted(set(value) - {"signal", "wrap_period"})
        if unknown:
            what = f"unknown key ({hint(str(unknown[0]), ('signal', 'wrap_period'))})"
            raise ConfigError(_key_path(path, str(unknown[0])), what)
        if "wrap_period" in value and value["wrap_period"] is not None:
            period = value["wrap_period"]
            if isinstance(period, bool) or not isinstance(period, int | float):
                raise ConfigError(_key_path(path, "wrap_period"), "expected a positive number")
            if not (math.isfinite(period) and period > 0):
                raise ConfigError(_key_path(path, "wrap_period"), "expected a positive number")
            wrap_period = float(period)
        value = value.get("signal")
        path = _key_path(path, "signal")
    if not isinstance(value, str) or value.count(".") != 1:
        raise ConfigError(path, f"expected 'Message.Signal', got {value!r}")
    message_name, signal_name = (part.strip() for part in value.split("."))
    if not message_name or not signal_name:
        raise ConfigError(path, f"expected 'Message.Signal', got {value!r}")
    return message_name, signal_name, wrap_period, path


def _find_signal(dbc: Dbc, message_name: str, signal_name: str, path: str) -> tuple[Message, Signal]:
    try:
        message = dbc.database.get_message_by_name(message_name)
    except KeyError:
        raise DbcError(dbc.path, f"{path}: no message {message_name!r} in the DBC") from None
    try:
        signal = message.get_signal_by_name(signal_name)
    except KeyError:
        raise DbcError(dbc.path, f"{path}: no signal {signal_name!r} in message {message_name!r}") from None
    return message, signal


def _signal_range(signal: Signal, path: str, dbc: Dbc) -> tuple[float, float]:
    """The physical range a mapped signal must have: the DBC's, or the raw range when not given."""
    if signal.is_float:
        bound = 3.4028234663852886e38 if signal.length == 32 else 1.7976931348623157e308
        raw_min, raw_max = -bound, bound
    elif signal.is_signed:
        raw_min, raw_max = -(2 ** (signal.length - 1)), 2 ** (signal.length - 1) - 1
    else:
        raw_min, raw_max = 0, 2**signal.length - 1
    lo, hi = sorted((raw_min * signal.scale + signal.offset, raw_max * signal.scale + signal.offset))
    minimum = float(signal.minimum) if signal.minimum is not None else lo
    maximum = float(signal.maximum) if signal.maximum is not None else hi
    if not minimum <= maximum:
        raise DbcError(dbc.path, f"{path}: signal {signal.name!r} has minimum > maximum")
    return minimum, maximum


def _e2e_layout(message: Message, e2e: E2EConfig, dbc: Dbc, path: str) -> E2ELayout:
    signal_names = {s.name for s in message.signals}
    crc_byte_index: int | None = None
    crc_signal = e2e.crc_signal if e2e.crc_signal in signal_names else None
    if crc_signal is not None:
        crc = message.get_signal_by_name(crc_signal)
        # The CRC is computed over whole bytes, so its own byte must hold nothing else.
        aligned = crc.start % 8 == (0 if crc.byte_order == "little_endian" else 7)
        if crc.length != 8 or crc.is_signed or crc.is_float or not aligned:
            raise DbcError(
                dbc.path,
                f"{path}: E2E CRC signal {message.name}.{crc_signal} must be an unsigned "
                "byte-aligned 8-bit signal",
            )
        crc_byte_index = crc.start // 8
    counter_signal = e2e.counter_signal if e2e.counter_signal in signal_names else None
    counter_modulo = 16
    if counter_signal is not None:
        counter = message.get_signal_by_name(counter_signal)
        if counter.is_signed or counter.is_float or not 2 <= counter.length <= 8:
            raise DbcError(
                dbc.path,
                f"{path}: E2E counter signal {message.name}.{counter_signal} must be an unsigned "
                "integer of 2..8 bits",
            )
        counter_modulo = 2**counter.length
    return E2ELayout(
        crc_signal=crc_signal,
        crc_byte_index=crc_byte_index,
        counter_signal=counter_signal,
        counter_modulo=counter_modulo,
        data_id=e2e_data_id(message),
    )


def _build(config: Mapping[str, Any], dbc: Dbc, where: str) -> SignalMap:
    if not isinstance(config, Mapping):
        raise ConfigError(where, "expected a mapping with commands and readings")
    unknown = sorted(str(k) for k in set(config) - _CONFIG_KEYS)
    if unknown:
        raise ConfigError(_key_path(where, unknown[0]), f"unknown key ({hint(unknown[0], _CONFIG_KEYS)})")
    e2e = _parse_e2e(config.get("e2e"), where)
    e2e_names = {e2e.crc_signal, e2e.counter_signal} - {None}

    signals: dict[str, SignalRef] = {}
    message_roles: dict[str, str] = {}
    mapped_by: dict[str, str] = {}  # "Message.Signal" -> key path that mapped it
    for role in ROLES:
        entries = config.get(role)
        if entries is None:
            continue
        role_path = _key_path(where, role)
        if not isinstance(entries, Mapping):
            raise ConfigError(role_path, "expected a mapping {canonical_name: Message.Signal}")
        for canonical_name, value in entries.items():
            path = _key_path(role_path, str(canonical_name))
            if not isinstance(canonical_name, str) or not canonical_name.isidentifier():
                raise ConfigError(path, "a canonical name is an identifier such as p_a_bar")
            if canonical_name in signals:
                raise ConfigError(path, f"{canonical_name!r} is mapped twice")
            message_name, signal_name, wrap_period, signal_path = _parse_entry(value, path)
            message, signal = _find_signal(dbc, message_name, signal_name, signal_path)
            dbc_name = f"{message_name}.{signal_name}"
            if dbc_name in mapped_by:
                raise ConfigError(path, f"{dbc_name} is already mapped by {mapped_by[dbc_name]}")
            if signal_name in e2e_names:
                raise ConfigError(path, f"{dbc_name} is an E2E signal, filled in by the codec")
            if signal.is_multiplexer or signal.multiplexer_ids:
                raise DbcError(dbc.path, f"{path}: multiplexed signal {dbc_name} is not supported")
            previous_role = message_roles.setdefault(message_name, role)
            if previous_role != role:
                raise ConfigError(
                    path,
                    f"message {message_name!r} is already in {_key_path(where, previous_role)}",
                )
            minimum, maximum = _signal_range(signal, path, dbc)
            mapped_by[dbc_name] = path
            signals[canonical_name] = SignalRef(
                canonical_name=canonical_name,
                role=role,
                message_name=message_name,
                signal_name=signal_name,
                unit=signal.unit or "",
                minimum=minimum,
                maximum=maximum,
                scale=float(signal.scale),
                offset=float(signal.offset),
                is_float=bool(signal.is_float),
                wrap_period=wrap_period,
            )
            if message.length > 8:
                raise DbcError(dbc.path, f"{path}: message {message_name!r} is longer than 8 bytes")
    if not signals:
        raise ConfigError(where, "maps no signal")
    layouts = {
        name: _e2e_layout(dbc.message(name), e2e, dbc, _key_path(where, role))
        for name, role in message_roles.items()
    }
    return SignalMap(
        dbc=dbc,
        signals=signals,
        message_roles=message_roles,
        e2e=e2e,
        e2e_layouts=layouts,
        where=where,
    )
