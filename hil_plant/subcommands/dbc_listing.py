"""The listing ``hil-plant dbc`` prints: messages, signals with their canonical names, and the bus
load of the default schedule (``hil_plant.subcommands.dbc`` parses the command; this module, which
loads cantools, is imported only when the command runs)."""

from __future__ import annotations

import argparse
import json
from typing import Any

from cantools.database.can import Message, Signal

from hil_plant.bus.dbc import (
    BusLoad,
    Dbc,
    cycle_time_ms,
    e2e_data_id,
    frame_bits,
    load_dbc,
    plant_bus_loads,
    plant_names,
    plant_scope,
)
from hil_plant.bus.plant_maps import default_signal_map_configs
from hil_plant.errors import ConfigError
from hil_plant.rigs import get_rig, rig_names


def _canonical_names(dbc: Dbc) -> dict[tuple[str, str], str]:
    """(message, signal) -> canonical name, over the default maps of the rigs framed by ``dbc``."""
    names: dict[tuple[str, str], str] = {}
    for config in default_signal_map_configs(dbc.path).values():
        for role in ("commands", "readings", "setpoints"):
            for canonical_name, value in config.get(role, {}).items():
                dbc_name = value["signal"] if isinstance(value, dict) else value
                message_name, signal_name = dbc_name.split(".")
                names[(message_name, signal_name)] = canonical_name
    return names


def _number(value: float | None) -> str:
    if value is None:
        return "-"
    if float(value).is_integer() and abs(value) < 1e9:
        return str(int(value))
    return f"{value:g}"


def _signal_dict(signal: Signal, canonical_name: str | None) -> dict[str, Any]:
    return {
        "name": signal.name,
        "canonical_name": canonical_name,
        "start_bit": signal.start,
        "length_bits": signal.length,
        "byte_order": signal.byte_order,
        "is_signed": signal.is_signed,
        "is_float": signal.is_float,
        "scale": signal.scale,
        "offset": signal.offset,
        "minimum": signal.minimum,
        "maximum": signal.maximum,
        "unit": signal.unit or "",
        "choices": {str(k): str(v) for k, v in (signal.choices or {}).items()},
    }


def _message_dict(message: Message, canonical: dict[tuple[str, str], str]) -> dict[str, Any]:
    return {
        "frame_id": message.frame_id,
        "name": message.name,
        "is_extended_id": message.is_extended_frame,
        "senders": list(message.senders),
        "dlc": message.length,
        "cycle_time_ms": cycle_time_ms(message),
        "plant": plant_scope(message),
        "e2e_data_id": e2e_data_id(message),
        "signals": [_signal_dict(s, canonical.get((message.name, s.name))) for s in message.signals],
    }


def _format_id(message: Message) -> str:
    return f"0x{message.frame_id:08X}" if message.is_extended_frame else f"0x{message.frame_id:03X}"


def _listing_lines(dbc: Dbc, messages: list[Message]) -> list[str]:
    canonical = _canonical_names(dbc)
    lines = [f"{dbc.path}: {len(messages)} messages"]
    for message in messages:
        cycle = cycle_time_ms(message)
        lines.append(
            f"{_format_id(message)} {message.name}  sender {','.join(message.senders) or '-'}"
            f"  dlc {message.length}  cycle {f'{cycle:g} ms' if cycle else 'event'}"
            f"  plant {plant_scope(message)}"
        )
        e2e_labels = {"Crc": "(E2E CRC)", "AliveCounter": "(E2E counter)"}
        for signal in message.signals:
            name = canonical.get((message.name, signal.name), e2e_labels.get(signal.name, ""))
            unit = f" {signal.unit}" if signal.unit else ""
            kind = "float" if signal.is_float else ("signed" if signal.is_signed else "unsigned")
            value_range = f"{_number(signal.minimum)}..{_number(signal.maximum)}"
            lines.append(
                f"    {signal.name:<17} {name:<22} {value_range}{unit}"
                f"  ({signal.length} bit {kind}, scale {signal.scale:g})"
            )
    return lines


def _load_lines(loads: list[BusLoad]) -> list[str]:
    lines = []
    for load in loads:
        title = f"plant {load.plant}" if load.plant else "all messages"
        lines.append(
            f"bus load, {title}: {load.bitrate_bit_s:.0f} bit/s, loop {load.loop_rate_hz:g} Hz, "
            f"{load.stuffing}-case bit stuffing (8-byte standard frame: {frame_bits(8)} bits)"
        )
        for message in load.messages:
            cycle = f"{message.cycle_time_ms:g} ms" if message.cycle_time_ms else "event"
            lines.append(
                f"  0x{message.frame_id:03X} {message.name:<17} {cycle:>8}"
                f"  {message.frames_per_s:8.1f} frames/s  {message.bits_per_s:9.0f} bit/s"
                f"  {message.load_pct:6.2f} %"
            )
        lines.append(
            f"  total {'':<22} {load.frames_per_s:8.1f} frames/s  {load.bits_per_s:9.0f} bit/s"
            f"  {load.load_pct:6.2f} %"
        )
        if load.event_messages:
            lines.append(f"  not counted (sent on event): {', '.join(load.event_messages)}")
    return lines


def _dbc_path(args: argparse.Namespace) -> str | None:
    """``--dbc``, else the DBC of the rig ``--plant`` names (a rig of another package brings its
    own), else the shipped one."""
    if args.dbc is not None or args.plant is None:
        return str(args.dbc) if args.dbc is not None else None
    return get_rig(args.plant).dbc if args.plant in rig_names() else None


def run(args: argparse.Namespace) -> int:
    dbc = load_dbc(_dbc_path(args))
    plants = plant_names(dbc)
    if args.plant is not None and args.plant not in plants:
        raise ConfigError(
            "--plant",
            f"{args.plant!r} owns no message in {dbc.path} (plants: {', '.join(plants) or 'none'})",
        )
    if args.bus_load is not None and args.bus_load <= 0:
        raise ConfigError("--bus-load", "the bitrate must be a positive number of bit/s")
    if not args.loop_rate_hz > 0:
        raise ConfigError("--loop-rate-hz", "the loop rate must be positive")
    messages = [m for m in dbc.messages if args.plant is None or plant_scope(m) in (args.plant, "shared")]
    loads: list[BusLoad] = []
    if args.bus_load is not None:
        loads = plant_bus_loads(
            dbc,
            args.bus_load,
            loop_rate_hz=args.loop_rate_hz,
            plants=[args.plant] if args.plant is not None else None,
        )
    if args.json:
        canonical = _canonical_names(dbc)
        document: dict[str, Any] = {
            "dbc": dbc.path,
            "messages": [_message_dict(m, canonical) for m in messages],
        }
        if args.bus_load is not None:
            document["bus_load"] = [load.as_dict() for load in loads]
        print(json.dumps(document, indent=2))
        return 0
    lines = _listing_lines(dbc, messages)
    if loads:
        lines.append("")
        lines.extend(_load_lines(loads))
    print("\n".join(lines))
    return 0
