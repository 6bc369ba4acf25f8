"""``hil-plant dbc``: list the messages of the DBC and the bus load of its default schedule.

::

    hil-plant dbc [--dbc FILE] [--bus-load BITRATE] [--loop-rate-hz 1000] [--plant NAME] [--json]

Without ``--dbc`` it reads the shipped ``dbc/hil_plant.dbc``, or the DBC of the rig ``--plant``
names when that rig brings its own (a rig of another package).

The listing gives, per message, its ID, name, sender, DLC, cycle time and plant, then each signal
with its canonical hil_plant name (from the default signal maps), range and unit. With
``--bus-load`` it adds the frames/s and load of each message and the total, per plant (the bus
carries one plant's messages and the shared ones), at worst-case bit stuffing. A DBC that does not
load ends with ``error: <file>: <what>`` and exit status 2.
"""

from __future__ import annotations

import argparse
from typing import Any


def add_subparser(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "dbc",
        description=__doc__.splitlines()[0] if __doc__ else "",
    )
    parser.add_argument(
        "--dbc", metavar="FILE", help="DBC file (default: the --plant rig's, else dbc/hil_plant.dbc)"
    )
    parser.add_argument(
        "--bus-load",
        metavar="BITRATE",
        type=int,
        help="also show the bus load at this bitrate in bit/s, e.g. 500000",
    )
    parser.add_argument(
        "--loop-rate-hz",
        type=float,
        default=1000.0,
        help="plant loop rate; the plant sends no message faster (default: 1000)",
    )
    parser.add_argument("--plant", help="only this plant's messages and the shared ones")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from hil_plant.subcommands.dbc_listing import run as run_listing

    return run_listing(args)
