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
from typing import Any

from hil_plant import __version__
from hil_plant.errors import BusError, HilPlantError, InputError

#: command -> (its module under hil_plant.subcommands, the line ``hil-plant --help`` shows for it).
#: Only the module of the command asked for is imported: ``hil-plant --help`` imports none of them,
#: and a command's numpy, numba or cantools are paid for by that command alone.
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "run": ("run", "the real-time plant loop on a CAN bus"),
    "simulate": ("simulate", "batch run faster than real time, same model and solver as the loop"),
    "reproduce": (
        "reproduce",
        "regenerate the papers' figures and a table of their numbers next to the model's",
    ),
    "accept": ("accept", "run an acceptance plan against a controller; JUnit XML + report"),
    "diagnose": ("diagnose", "sim-to-real gap diagnosis of recorded runs against a plant config"),
    "bench": ("bench", "benchmark figures as JSON on the last line"),
    "dbc": ("dbc", "list the DBC's messages and the bus load they make"),
    "rigs": ("rigs", "list the rigs found, where each comes from, its inputs and readings"),
    "plot": ("plot", "plot a simulate CSV, a run's signals.csv or frame log, or an acceptance trace.csv"),
    "campaign": ("campaign", "sweeps and Monte Carlo over a rig: many independent points on Dask"),
}


class _ArgumentParser(argparse.ArgumentParser):
    """argparse that reports bad arguments as ``error: <prog>: <what>`` with exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"error: {self.prog}: {message}\n")
        raise SystemExit(2)


class _CommandHelp:
    """``subparsers`` as a command's ``add_subparser`` sees it, with the command's help line from
    ``SUBCOMMANDS`` (written once there, where ``--help`` reads it without importing the command)."""

    def __init__(self, subparsers: Any, help_line: str) -> None:
        self._subparsers = subparsers
        self._help = help_line

    def add_parser(self, name: str, **kwargs: Any) -> argparse.ArgumentParser:
        kwargs.setdefault("help", self._help)
        parser: argparse.ArgumentParser = self._subparsers.add_parser(name, **kwargs)
        return parser


def requested_command(argv: Sequence[str]) -> str | None:
    """The command ``argv`` asks for: its first word that is not an option (the top-level options
    take no value), or None."""
    for word in argv:
        if not word.startswith("-"):
            return word if word in SUBCOMMANDS else None
    return None


def build_parser(argv: Sequence[str] = (), *, every_command: bool = False) -> argparse.ArgumentParser:
    """The parser for ``argv``: the command it asks for in full, every other command as its help
    line only (``every_command``: all in full, for tools that walk every command's options)."""
    parser = _ArgumentParser(
        prog="hil-plant",
        description="Real-time hardware-in-the-loop plant emulator for hydraulic servo drives, over CAN.",
    )
    parser.add_argument("--version", action="version", version=f"hil-plant {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks instead of one-line errors")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_ArgumentParser)
    subparsers.required = True
    wanted = requested_command(argv)
    for name, (module_name, help_line) in SUBCOMMANDS.items():
        if not every_command and name != wanted:
            subparsers.add_parser(name, help=help_line)
            continue
        try:
            module = importlib.import_module(f"hil_plant.subcommands.{module_name}")
        except ModuleNotFoundError as err:
            if err.name and err.name.startswith("hil_plant.subcommands"):
                continue  # command not built yet: it is simply not offered
            raise
        module.add_subparser(_CommandHelp(subparsers, help_line))
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    words = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(words)
    args = parser.parse_args(words)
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
