"""``hil-plant plot FILE [SIGNAL ...]``: signals over time, one panel per unit (``hil_plant.plot``)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any


def add_subparser(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "plot",
        description=(
            "Plot signals over time, one panel per unit, as cantools plot does. FILE is a CSV with a "
            "time_s column (simulate --out, run --log's signals.csv, accept --report's trace.csv) or "
            "a frame log (frames.log candump, .blf, .asc, .mf4, python-can .csv) decoded through the "
            "DBC. SIGNAL is a name or an fnmatch pattern ('p_*', 'HstFeedbackFast.*'); default: "
            "every signal with a unit."
        ),
    )
    parser.add_argument("file", metavar="FILE", help="CSV with time_s, or a frame log")
    parser.add_argument("signals", nargs="*", metavar="SIGNAL", help="signals to plot (names or patterns)")
    parser.add_argument(
        "--out",
        metavar="PNG",
        help="write the figure to PNG instead of showing it (without a display: FILE.png)",
    )
    parser.add_argument("--dbc", metavar="DBC", help="DBC to decode a frame log (default: the shipped one)")
    parser.add_argument("--title", help="figure title (default: FILE)")
    parser.set_defaults(func=_run)


def _has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")) or sys.platform in (
        "darwin",
        "win32",
    )


def _run(args: argparse.Namespace) -> int:
    from hil_plant.errors import ConfigError
    from hil_plant.plot import load_series, plot_series, select_series

    series = select_series(load_series(args.file, args.dbc), args.signals, args.file)
    title = args.title if args.title is not None else str(args.file)
    out = args.out
    if out is None and not _has_display():
        out = str(Path(args.file).with_suffix(".png"))
        sys.stderr.write(f"no display: writing {out} (--out PNG to choose)\n")
    if out is None:
        import matplotlib.pyplot as plt

        plot_series(series, title, figure=plt.figure())
        plt.show()
        return 0
    figure = plot_series(series, title)
    try:
        figure.savefig(out, dpi=100)
    except (OSError, ValueError) as err:
        raise ConfigError("--out", f"cannot write {out}: {getattr(err, 'strerror', None) or err}") from err
    units = sorted({s.unit or "(no unit)" for s in series})
    sys.stdout.write(f"{out}: {len(series)} signals in {len(figure.axes)} panels ({', '.join(units)})\n")
    return 0
