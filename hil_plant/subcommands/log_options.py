"""``--log-format`` and ``--frames``: the frame log in the user's format (``hil_plant.runtime.frame_log``).

Shared by the commands that run the plant loop with a ``--log DIR`` (``run``), so each reads the
options the same way.
"""

from __future__ import annotations

import argparse
from typing import Any

from hil_plant.errors import ConfigError
from hil_plant.runtime.frame_log import FRAME_LOG_FILES, FRAME_LOG_FORMATS, frame_log_format

__all__ = ["add_frame_log_options", "frame_log_kwargs"]


def add_frame_log_options(parser: argparse.ArgumentParser) -> None:
    files = ", ".join(f"{fmt}: {name}" for fmt, name in FRAME_LOG_FILES.items())
    parser.add_argument(
        "--log-format",
        choices=FRAME_LOG_FORMATS,
        help=f"format of the frame log in --log DIR ({files}; default candump; mf4 needs the mf4 extra)",
    )
    parser.add_argument(
        "--frames",
        metavar="FILE",
        help="write the frame log to FILE, its extension choosing the format (.log candump, .blf, "
        ".asc, .mf4, .csv); with --log DIR the other logs still go to DIR",
    )


def frame_log_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """``RunRecorder``'s frame log arguments from the options (checked here, before the run)."""
    if args.frames is not None:
        if args.log_format is not None:
            raise ConfigError(
                "--log-format", "--frames FILE's extension names the format: give one of the two"
            )
        frame_log_format(args.frames)  # an unknown extension fails before the run, not after
        return {"frames_path": args.frames}
    if args.log_format is not None and not args.log:
        raise ConfigError("--log-format", "is the format of the frame log in --log DIR: give --log DIR too")
    return {"frame_format": args.log_format or "candump"}
