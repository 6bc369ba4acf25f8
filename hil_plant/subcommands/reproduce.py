"""``hil-plant reproduce``: regenerate the source papers' figures and a table of their stated numbers
next to the model's (``DIR/report.md``, ``DIR/rows.json``, one PNG per figure)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from hil_plant.errors import ConfigError
from hil_plant.subcommands.human import add_json_option, report, reproduce_lines


def add_subparser(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "reproduce",
        description=(
            "Run the studies of Dasgupta et al. (2006, plant hst, Figs. 7-15) and Hancu et al. (2005, "
            "plant cylinder, Figs. 5-6) on the shipped configs; write one PNG per figure, report.md "
            "(paper value, model value, agrees yes/partly/no) and rows.json into DIR."
        ),
    )
    parser.add_argument("--out", required=True, metavar="DIR", help="folder to write (created if missing)")
    parser.add_argument("--only", metavar="RIG", help="run the studies of one rig only (hst, cylinder)")
    add_json_option(parser)
    parser.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    # imported here so that `hil-plant --help` does not load matplotlib and the models
    from hil_plant.reproduce.papers import reproducible_rigs
    from hil_plant.reproduce.report import reproduce

    if args.only is not None and args.only not in reproducible_rigs():
        known = ", ".join(reproducible_rigs())
        raise ConfigError("--only", f"rig {args.only!r} has no paper studies (rigs with studies: {known})")
    out_dir = Path(args.out)
    if out_dir.exists() and not out_dir.is_dir():
        raise ConfigError("--out", f"{out_dir} exists and is not a folder")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ConfigError("--out", f"cannot create {out_dir}: {err.strerror or err}") from err
    result = reproduce(out_dir, args.only)
    counts = {a: sum(1 for row in result.rows if row.agrees == a) for a in ("yes", "partly", "no")}
    summary = {
        "out": str(out_dir),
        "report": str(result.report_path),
        "figures": len(result.figures),
        "rows": len(result.rows),
        **counts,
        "wall_s": round(result.elapsed_s, 2),
    }
    report(args, summary, reproduce_lines)
    return 0
