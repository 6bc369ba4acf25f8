"""``hil-plant <command>``: the command-line entry point.

One module per command under ``hil_plant.subcommands``, each with ``add_subparser(subparsers)``
(the cantools style). Commands are imported lazily through a table, so a missing optional piece breaks
only its own command. Bad input ends with ``error: <where>: <what>`` and exit status 2, never a
traceback, unless ``--debug`` is given.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence

from hil_plant import __version__
from hil_plant.errors import BusError, HilPlantError, InputError

# command name -> module under hil_plant.subcommands
SUBCOMMANDS: dict[str, str] = {
    "run": "run",
    "simulate": "simulate",
    "reproduce": "reproduce",
    "accept": "accept",
    "diagnose": "diagnose",
    "bench": "bench",
    "dbc": "dbc",
    "rigs": "rigs",
    "plot": "plot",
    "campaign": "campaign",
}


class _ArgumentParser(argparse.ArgumentParser):
    """argparse that reports bad arguments as ``error: <prog>: <what>`` with exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"error: {self.prog}: {message}\n")
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    parser = _ArgumentParser(
        prog="hil-plant",
        description="Real-time hardware-in-the-loop plant emulator for hydraulic servo drives, over CAN.",
    )
    parser.add_argument("--version", action="version", version=f"hil-plant {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks instead of one-line errors")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_ArgumentParser)
    subparsers.required = True
    for module_name in SUBCOMMANDS.values():
        try:
            module = importlib.import_module(f"hil_plant.subcommands.{module_name}")
        except ModuleNotFoundError as err:
            if err.name and err.name.startswith("hil_plant.subcommands"):
                continue  # command not built yet: it is simply not offered
            raise
        module.add_subparser(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        result = args.func(args)
    except InputError as err:
        if args.debug:
            raise
        sys.stderr.write(f"error: {err}\n")
        return 2
    except BusError as err:
        if args.debug:
            raise
        sys.stderr.write(f"error: bus: {err}\n")
        if err.advice:
            sys.stderr.write(err.advice + "\n")
        return 3
    except HilPlantError as err:
        if args.debug:
            raise
        sys.stderr.write(f"error: {err}\n")
        return 1
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        # the reader went away (``hil-plant dbc | head``): stop quietly, as a shell tool would.
        # stdout is pointed at /dev/null so the interpreter's final flush cannot fail again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141  # 128 + SIGPIPE, the status a shell gives a writer killed by the broken pipe
    return int(result or 0)


if __name__ == "__main__":
    raise SystemExit(main())
