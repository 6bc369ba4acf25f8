"""``hil-plant bench startup``: what a person waits for before any command does its work.

Each figure is the wall time of a fresh interpreter, from its start to its exit (a subprocess, as a
shell runs the command), the median of ``--repeats`` runs, each pair run back to back so that a busy
machine slows both alike:

- ``help_s``: ``hil-plant --help`` as it is, with the command table alone (``hil_plant.cli``: only
  the command asked for is imported);
- ``eager_help_s``: the same parser built with every command imported (``build_parser(...,
  every_command=True)``), which is what ``--help`` cost while every command was imported up front:
  the baseline of the ratio, timed in the same run;
- ``command_help_s``: ``hil-plant dbc --help``, a command whose own module pulls in cantools.

``ratio`` is ``help_s / eager_help_s``.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from typing import Any

from hil_plant.errors import ConfigError

_HELP = "from hil_plant.cli import main; main(['--help'])"
_EAGER_HELP = (
    "from hil_plant.cli import build_parser; build_parser(every_command=True).parse_args(['--help'])"
)
_COMMAND_HELP = "from hil_plant.cli import main; main(['dbc', '--help'])"


def _wall_s(code: str) -> float:
    started = time.perf_counter()
    subprocess.run(
        [sys.executable, "-c", code], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False
    )
    return time.perf_counter() - started


def run_startup_bench(args: argparse.Namespace) -> dict[str, Any]:
    repeats = int(getattr(args, "repeats", 7))
    if repeats < 1:
        raise ConfigError("--repeats", f"must be at least 1, got {repeats}")
    runs: dict[str, list[float]] = {"help_s": [], "eager_help_s": [], "command_help_s": []}
    for _ in range(repeats):
        runs["help_s"].append(_wall_s(_HELP))
        runs["eager_help_s"].append(_wall_s(_EAGER_HELP))
        runs["command_help_s"].append(_wall_s(_COMMAND_HELP))
    medians = {name: round(statistics.median(times), 4) for name, times in runs.items()}
    return {
        "bench": "startup",
        "repeats": repeats,
        **medians,
        "ratio": round(medians["help_s"] / medians["eager_help_s"], 3),
        "python": sys.version.split()[0],
    }
