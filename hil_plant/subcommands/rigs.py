"""``hil-plant rigs``: the rigs found (shipped and registered by other packages), where each comes
from, its inputs and readings, and what it supports (bus, reference loop, diagnosis, paper studies).
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from hil_plant.errors import ConfigError


def add_subparser(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "rigs",
        description=__doc__.splitlines()[0] if __doc__ else "",
    )
    parser.add_argument("name", nargs="?", help="show one rig only")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead")
    parser.set_defaults(func=run)


def _effects(rig: Any) -> dict[str, list[str]]:
    """effect id -> the parameters a fault script's ``set`` may give (``Rig.effects``)."""
    if rig.effects is None:
        return {}
    from hil_plant.config import rig_effects

    return {
        a.effect_id: [p.name for p in a.params if not p.boolean]
        for a in rig_effects(rig, f"rig {rig.name}").ATTACHMENTS
    }


def _describe(name: str) -> dict[str, Any]:
    from hil_plant.rigs import get_rig

    rig = get_rig(name)
    model = rig.model
    return {
        "name": rig.name,
        "origin": rig.origin,
        "summary": rig.summary,
        "paper": model.paper,
        "config": rig.config,
        "inputs": list(model.input_names),
        "readings": list(model.output_names),
        "states": len(model.state_names),
        "bus": bool(rig.signal_map),
        "dbc": rig.dbc or "dbc/hil_plant.dbc",
        "reference_loop": None
        if rig.reference_loop is None
        else {
            "command": rig.reference_loop.command_name,
            "measurement": rig.reference_loop.measurement_name,
            "setpoint": rig.reference_loop.default_setpoint,
        },
        "diagnosis": rig.diagnosis is not None,
        "effects": _effects(rig),
        "reproduce": rig.reproduce.paper if rig.reproduce is not None else None,
    }


def _supports(info: dict[str, Any]) -> str:
    found = [
        what
        for what, present in (
            ("run", info["bus"]),
            ("accept", info["bus"] and info["reference_loop"] is not None),
            ("diagnose", info["diagnosis"]),
            ("reproduce", info["reproduce"] is not None),
        )
        if present
    ]
    return ", ".join(["simulate", *found])


def run(args: argparse.Namespace) -> int:
    from hil_plant.rigs import rig_entries

    entries, shadowed = rig_entries()
    names = [entry.name for entry in entries]
    if args.name is not None and args.name not in names:
        raise ConfigError("rigs", f"unknown rig {args.name!r}; known: {', '.join(names)}")
    selected = [args.name] if args.name is not None else names
    rigs = [_describe(name) for name in selected]
    if args.json:
        data = {
            "rigs": rigs,
            "shadowed": [{"name": e.name, "origin": e.origin, "kept": e.shadowed_by} for e in shadowed],
        }
        print(json.dumps(data))
        return 0
    out = sys.stdout
    for info in rigs:
        out.write(f"{info['name']}  ({info['origin']})  {info['summary']}\n")
        out.write(f"  config    {info['config']}\n")
        out.write(f"  inputs    {', '.join(info['inputs'])}\n")
        out.write(f"  readings  {', '.join(info['readings'])}\n")
        out.write(f"  commands  {_supports(info)}\n")
        if info["effects"]:
            out.write(f"  effects   {', '.join(info['effects'])}\n")
    for entry in shadowed:
        out.write(
            f"warning: rig {entry.name!r} from {entry.origin} is shadowed by the one from "
            f"{entry.shadowed_by}\n"
        )
    return 0
