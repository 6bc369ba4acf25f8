"""Plots of what a run left behind (``hil-plant plot``): time on x, one panel per unit.

Three kinds of file, told apart by their content, not only their name:

* a CSV with a ``time_s`` column: ``hil-plant simulate --out``, a run's ``signals.csv``, an
  acceptance report's ``trace.csv``. A column's unit is its canonical name's suffix
  (``p_motor_in_bar`` -> bar, ``speed_rad_s`` -> rad/s); status columns have none.
* a frame log (``frames.log`` candump, ``.blf``, ``.asc``, ``.mf4`` or python-can's ``.csv``), read
  by python-can's ``can.LogReader`` and decoded through the DBC with cantools. Signals are named
  ``Message.Signal`` as ``cantools plot`` names them, with the DBC's units; time is seconds from the
  first frame (a wall-clock log carries Unix time).

Signals are picked by name or by an ``fnmatch`` pattern (``'p_*'``, ``'HstFeedbackFast.*'``); a
frame log's signal may also be named without its message when only one message has it. Without
names: every column of a CSV, every signal with a unit of a frame log (the E2E CRC and counter have
none, and would bury the rest). A name that matches nothing is an error with the closest names.

The figure follows ``cantools plot``: panels stacked on one shared time axis, a grid, a legend in
each panel, the unit as the y label.
"""

from __future__ import annotations

import csv
import fnmatch
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hil_plant.errors import DataError
from hil_plant.suggest import closest

__all__ = ["Series", "load_series", "plot_series", "select_series", "unit_of"]

#: canonical name suffix -> unit, longest first where one ends another (``_mm_s`` before ``_s``)
UNIT_SUFFIXES: tuple[tuple[str, str], ...] = (
    ("_rad_s", "rad/s"),
    ("_mm_s", "mm/s"),
    ("_m_s", "m/s"),
    ("_Nsm5", "N s/m^5"),
    ("_lpm", "l/min"),
    ("_bar", "bar"),
    ("_mA", "mA"),
    ("_pct", "%"),
    ("_rad", "rad"),
    ("_Nm", "N m"),
    ("_mm", "mm"),
    ("_kg", "kg"),
    ("_kN", "kN"),
    ("_N", "N"),
    ("_A", "A"),
    ("_V", "V"),
    ("_Pa", "Pa"),
    ("_m", "m"),
    ("_s", "s"),
)
#: The panel of signals without a unit (status, counters)
NO_UNIT = ""
#: Extensions python-can's LogReader reads as frame logs (a .csv is one only with its own header)
FRAME_LOG_SUFFIXES = (".log", ".blf", ".asc", ".mf4")
_CAN_CSV_HEADER = "timestamp,arbitration_id,extended,remote,error,dlc,data"


@dataclass(eq=False)
class Series:
    """One signal over time."""

    name: str
    unit: str
    time_s: np.ndarray
    values: np.ndarray
    aliases: tuple[str, ...] = field(default=())
    #: plotted when no names are given
    by_default: bool = True


def unit_of(name: str) -> str:
    """The unit a canonical name's suffix says (``p_a_bar`` -> ``bar``), else ``NO_UNIT``."""
    for suffix, unit in UNIT_SUFFIXES:
        if name.endswith(suffix) and len(name) > len(suffix):
            return unit
    return NO_UNIT


def _read_signal_csv(path: Path, header: list[str], reader: Any) -> list[Series]:
    where = str(path)
    rows: list[list[float]] = []
    for line_number, row in enumerate(reader, start=2):
        if not row:
            continue
        if len(row) != len(header):
            raise DataError(where, f"line {line_number}: {len(row)} values for {len(header)} columns")
        try:
            rows.append([float(value) if value != "" else math.nan for value in row])
        except ValueError as err:
            raise DataError(where, f"line {line_number}: not a number ({err})") from None
    if not rows:
        raise DataError(where, "no rows after the header")
    table = np.asarray(rows, dtype=float)
    time_column = header.index("time_s")
    time_s = table[:, time_column]
    return [
        Series(name, unit_of(name), time_s, table[:, i]) for i, name in enumerate(header) if i != time_column
    ]


def _read_frame_log(path: Path, dbc_path: str | Path | None) -> list[Series]:
    import can

    from hil_plant.bus.dbc import load_dbc

    where = str(path)
    database = load_dbc(dbc_path).database
    stamps: dict[str, list[float]] = {}
    values: dict[str, list[float]] = {}
    units: dict[str, str] = {}
    short: dict[str, list[str]] = {}
    first_s: float | None = None
    frames = 0
    try:
        with can.LogReader(path) as reader:
            for frame in reader:
                if frame.is_error_frame or frame.is_remote_frame:
                    continue
                frames += 1
                try:
                    message = database.get_message_by_frame_id(frame.arbitration_id)
                    decoded = message.decode(bytes(frame.data), decode_choices=False)
                except Exception:  # an id the DBC lacks, or a frame it cannot decode
                    continue
                if not isinstance(decoded, dict):
                    continue  # a multiplexed container: not in hil_plant's DBC
                if first_s is None:
                    first_s = frame.timestamp
                t_s = frame.timestamp - first_s
                for signal_name, value in decoded.items():
                    name = f"{message.name}.{signal_name}"
                    if name not in values:
                        values[name], stamps[name] = [], []
                        units[name] = message.get_signal_by_name(signal_name).unit or NO_UNIT
                        short.setdefault(signal_name, []).append(name)
                    stamps[name].append(t_s)
                    values[name].append(float(value) if isinstance(value, int | float) else math.nan)
    except (OSError, ValueError, EOFError) as err:
        raise DataError(where, f"cannot read it as a frame log: {err}") from err
    if not values:
        said = f"{frames} frames, none of them a message of the DBC" if frames else "no frames in it"
        raise DataError(where, said)
    unique_short = {names[0]: signal for signal, names in short.items() if len(names) == 1}
    return [
        Series(
            name,
            units[name],
            np.asarray(stamps[name]),
            np.asarray(values[name]),
            (unique_short[name],) if name in unique_short else (),
            by_default=units[name] != NO_UNIT,
        )
        for name in values
    ]


def load_series(path: str | Path, dbc_path: str | Path | None = None) -> list[Series]:
    """Every signal in ``path`` (module docstring): a CSV with ``time_s`` or a frame log."""
    file = Path(path)
    where = str(path)
    if not file.is_file():
        raise DataError(where, "no such file" if not file.exists() else "not a file")
    if file.suffix.lower() in FRAME_LOG_SUFFIXES:
        return _read_frame_log(file, dbc_path)
    try:
        with open(file, encoding="utf-8", newline="") as handle:
            reader = csv.reader(handle)
            header = next(reader, None)
            if header is None:
                raise DataError(where, "empty file")
            header = [column.strip() for column in header]
            if "time_s" in header:
                return _read_signal_csv(file, header, reader)
    except UnicodeDecodeError:
        raise DataError(where, "not a text CSV (frame logs: .log, .blf, .asc, .mf4, .csv)") from None
    if ",".join(header) == _CAN_CSV_HEADER:
        return _read_frame_log(file, dbc_path)
    raise DataError(
        where,
        "neither a CSV with a time_s column (simulate, signals.csv, trace.csv) nor a frame log "
        "(.log candump, .blf, .asc, .mf4, python-can's .csv)",
    )


def select_series(series: Sequence[Series], names: Sequence[str], where: str) -> list[Series]:
    """The series ``names`` pick (names, aliases or fnmatch patterns), in that order.

    No names: the series plotted by default (module docstring). A name that picks nothing is a
    ``DataError`` with the closest names."""
    if not names:
        defaults = [s for s in series if s.by_default]
        if not defaults:
            # a frame log decoded through a DBC that is not its own matches only the bench's and
            # status messages, whose signals carry no unit: say what is there instead of an empty plot
            found = ", ".join(s.name for s in series[:12]) + (", ..." if len(series) > 12 else "")
            raise DataError(
                where,
                f"no signal with a unit to plot by default (found {len(series)} without one: {found}); "
                "name the signals to plot, or pass the DBC the log was recorded with (--dbc)",
            )
        return defaults
    chosen: list[Series] = []
    for pattern in names:
        picked = [s for s in series if any(fnmatch.fnmatchcase(n, pattern) for n in (s.name, *s.aliases))]
        if not picked:
            known = [n for s in series for n in (s.name, *s.aliases)]
            match = closest(pattern, known)
            said = f"did you mean `{match}`?" if match is not None else f"signals: {', '.join(known)}"
            raise DataError(where, f"no signal {pattern!r} ({said})")
        chosen.extend(s for s in picked if s not in chosen)
    return chosen


def plot_series(series: Sequence[Series], title: str = "", figure: Any = None) -> Any:
    """A matplotlib figure: one panel per unit (in first-seen order), time shared on x.

    ``figure``: draw into this one (pyplot's, to show on the screen); else a new ``Figure`` that
    needs no display (``figure.savefig``)."""
    from matplotlib.figure import Figure

    by_unit: dict[str, list[Series]] = {}
    for s in series:
        by_unit.setdefault(s.unit, []).append(s)
    panels = len(by_unit)
    size = (10.0, max(2.2 * panels, 3.0))
    if figure is None:
        figure = Figure(figsize=size, layout="constrained")
    else:
        figure.set_size_inches(*size)
        figure.set_layout_engine("constrained")
    axes = figure.subplots(panels, 1, sharex=True, squeeze=False)[:, 0]
    for ax, (unit, members) in zip(axes, by_unit.items(), strict=True):
        for s in members:
            ax.plot(s.time_s, s.values, label=s.name, linewidth=1.0)
        ax.set_ylabel(unit if unit != NO_UNIT else "(no unit)")
        ax.grid(True)
        ax.legend(loc="upper right", fontsize="small")
    axes[-1].set_xlabel("time [s]")
    if title:
        figure.suptitle(title)
    return figure
