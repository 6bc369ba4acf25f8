"""Recorded runs for the gap diagnosis: CSV loading and validation, and the MTS raw-file converter.

A recorded run is a CSV (optionally gzip-compressed, ``.csv.gz``) with a header of canonical signal
names, ``time_s`` first (architecture: "Every time series starts with time_s"), one row per sample.
The commands logged are the model's inputs; the readings present are compared with the model;
other columns are ignored. A reading of the model that the file lacks is not compared, and the run
says so (``MeasuredRun.missing_readings``: why, and which unknown column may be it, e.g. force_N
logged as ``load_force``). Every problem ends in a :class:`~hil_plant.errors.DataError` naming the
file and the column (and the row where there is one):

- a missing ``time_s`` or required command column, or no reading to compare;
- a column whose name is a canonical signal in another unit (``speed_rpm`` for ``speed_rad_s``,
  ``p_motor_in_psi``): units are part of the name, and a silent mix-up would be diagnosed as a gap;
- a cell that is not a number, a run of NaN or empty cells, a time that does not increase.

Rows are numbered as a spreadsheet shows them: the header is row 1.

The MTS raw format (``data/mts_mr_damper/README.md``): 7 header lines, then
``sample, date/time, CHANNEL0, CHANNEL1, CHANNEL2[, event]``; CHANNEL0 x 10 -> measured
displacement in mm, CHANNEL1 x 9806.65 -> load cell force in N, CHANNEL2 x 10 -> commanded
displacement in mm. :func:`convert_mts_raw` writes the canonical CSV
``time_s, position_cmd_mm, position_mm, force_N``.
"""

from __future__ import annotations

import difflib
import gzip
import io
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hil_plant.errors import DataError
from hil_plant.models.base import FloatArray

# unit suffixes of signal names: a column "<stem>_<unit>" whose stem is that of a canonical name but
# whose unit is another one is a unit error, not an extra column
UNIT_TOKENS: tuple[str, ...] = (
    "rad_s",
    "deg_s",
    "rpm",
    "rad",
    "deg",
    "rev",
    "bar",
    "mbar",
    "psi",
    "Pa",
    "kPa",
    "MPa",
    "mA",
    "A",
    "uA",
    "lpm",
    "l_min",
    "gpm",
    "m3_s",
    "cm3_s",
    "Nm",
    "kNm",
    "Nmm",
    "N",
    "kN",
    "lbf",
    "mm",
    "m",
    "cm",
    "um",
    "in",
    "mm_s",
    "m_s",
    "cm_s",
    "in_s",
    "pct",
    "percent",
    "frac",
    "s",
    "ms",
    "us",
    "min",
    "kg",
    "g",
    "Nsm5",
    "V",
    "mV",
    "Hz",
)

MTS_SCALES = {"position_mm": 10.0, "force_N": 9806.65, "position_cmd_mm": 10.0}
MTS_HEADER_LINES = 7


@dataclass(frozen=True)
class Signal:
    """A canonical signal name split into its stem and unit (``speed`` + ``rad_s``)."""

    name: str
    stem: str
    unit: str


def split_unit(name: str, unit: str) -> Signal:
    if not name.endswith("_" + unit):
        raise ValueError(f"{name!r} does not end in its unit {unit!r}")
    return Signal(name, name[: -len(unit) - 1], unit)


def canonical_signal(name: str) -> Signal:
    """The stem and unit of a canonical name, by the longest unit suffix it ends with."""
    for unit in sorted(UNIT_TOKENS, key=len, reverse=True):
        if name.endswith("_" + unit) and len(name) > len(unit) + 1:
            return Signal(name, name[: -len(unit) - 1], unit)
    return Signal(name, name, "")


def unit_mismatch(column: str, canonical: Sequence[str]) -> str | None:
    """The canonical name a column means in another unit, or None when it is not one."""
    for name in canonical:
        signal = canonical_signal(name)
        if column == name or not signal.unit:
            continue
        prefix = signal.stem + "_"
        if column.startswith(prefix) and column[len(prefix) :] in UNIT_TOKENS:
            return name
    return None


@dataclass
class MeasuredRun:
    """One recorded run on a uniform time grid."""

    path: str
    time_s: FloatArray
    inputs: dict[str, FloatArray]  # every model input; missing ones hold a constant default
    readings: dict[str, FloatArray]  # the readings the run carries
    defaulted_inputs: dict[str, float] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    #: readings of the model the file has no column for, each with why it is not compared
    missing_readings: dict[str, str] = field(default_factory=dict)

    @property
    def dt_s(self) -> float:
        return float(self.time_s[1] - self.time_s[0])

    @property
    def n(self) -> int:
        return int(self.time_s.size)

    def input_matrix(self, names: Sequence[str]) -> FloatArray:
        return np.column_stack([self.inputs[name] for name in names])

    def segment(self, start: int, stop: int, suffix: str) -> MeasuredRun:
        """Rows start:stop as a run of its own (time kept, so regimes and plots line up)."""
        return MeasuredRun(
            f"{self.path}{suffix}",
            self.time_s[start:stop].copy(),
            {k: v[start:stop].copy() for k, v in self.inputs.items()},
            {k: v[start:stop].copy() for k, v in self.readings.items()},
            dict(self.defaulted_inputs),
            list(self.notes),
            dict(self.missing_readings),
        )


#: a logged input's change between two samples is a jump, not a smooth slope, where it is more than
#: this many times the larger of the changes either side of it (``interval_inputs``)
JUMP_RATIO = 3.0


def interval_inputs(samples: FloatArray, readings: FloatArray) -> FloatArray:
    """Each sample interval's inputs of a log sampled slower than the model is integrated: rows =
    samples, columns = inputs (``samples``) and readings scaled to their ranges (``readings``); row k
    drives the interval from sample k to k + 1.

    A smooth input (a sweep, a ramp, a controller's output between its setpoint's steps) is the
    mean of the samples either side of the interval: held from the sample that shows it, a sweep
    would reach the model half a sample late. A jump (a change more than ``JUMP_RATIO`` times the
    changes either side of it: a command step, a load valve switched) came at a time within the
    interval that the inputs do not say, and the readings do: a step at the sample that first shows
    it (a bench whose command steps at the ticks of the clock that logs it) has the readings there
    still on their way before it, one within the interval has them bent off that way already. The
    share of the interval after the step is the readings' bend at that sample over their bends
    there and at the next one (``_share_after_jump``). Spread over the whole interval, a step at the
    sample acted half a sample early: on the hst's pressures, which follow a step of the valve
    within that half sample, one sample 70 bar off the log at every step of a 200 Hz log."""
    found = np.array(samples, dtype=np.float64, copy=True)
    if found.shape[0] < 2:
        return found
    change = np.abs(np.diff(samples, axis=0))
    before = np.vstack([np.zeros((1, change.shape[1])), change[:-1]])
    after = np.vstack([change[1:], np.zeros((1, change.shape[1]))])
    jump = change > JUMP_RATIO * np.maximum(before, after)
    share = np.full(change.shape[0], 0.5)
    for k in np.nonzero(np.any(jump, axis=1))[0]:
        share[k] = _share_after_jump(readings, int(k))
    found[:-1] = np.where(
        jump, samples[:-1] + share[:, None] * (samples[1:] - samples[:-1]), 0.5 * (samples[:-1] + samples[1:])
    )
    return found


def _share_after_jump(readings: FloatArray, k: int) -> float:
    """The share of interval k (samples k to k + 1) after an input's jump in it: the readings' bend
    off their line at sample k + 1 (y[k+1] - 2 y[k] + y[k-1], summed over the readings in absolute
    value) over that bend and the next one at k + 2. Nothing bent before the next sample: the jump
    came at it (0); bent there already and on a line after: early in the interval (towards 1).
    Half where the run's ends or the readings leave it open."""
    if k < 1 or k + 2 >= readings.shape[0]:
        return 0.5
    stretch = readings[k - 1 : k + 3]
    bends = np.abs(stretch[2:] - 2.0 * stretch[1:-1] + stretch[:-2])
    bends = bends[:, np.all(np.isfinite(bends), axis=0)]
    at, next_ = float(np.sum(bends[0])), float(np.sum(bends[1]))
    if not at + next_ > 0.0:
        return 0.5
    return at / (at + next_)


def _open_text(path: Path) -> io.TextIOBase:
    if path.suffix == ".gz":
        return io.TextIOWrapper(gzip.open(path, "rb"), encoding="utf-8")
    return open(path, encoding="utf-8")


def _read_table(path: Path) -> tuple[list[str], list[list[str]]]:
    where = str(path)
    try:
        with _open_text(path) as handle:
            text = handle.read()
    except FileNotFoundError:
        raise DataError(where, "file not found") from None
    except (OSError, UnicodeDecodeError, EOFError) as err:
        raise DataError(where, f"cannot read: {err}") from err
    lines = [line for line in text.splitlines() if line.strip()]
    if not lines:
        raise DataError(where, "file is empty")
    header = [name.strip() for name in lines[0].split(",")]
    if any(not name for name in header):
        raise DataError(where, f"header has an empty column name: {lines[0]!r}")
    duplicates = sorted({name for name in header if header.count(name) > 1})
    if duplicates:
        raise DataError(where, f"column {duplicates[0]!r}: appears more than once in the header")
    rows = [line.split(",") for line in lines[1:]]
    return header, rows


def _column_values(where: str, name: str, index: int, rows: list[list[str]]) -> FloatArray:
    values = np.empty(len(rows))
    for r, row in enumerate(rows):
        if index >= len(row):
            raise DataError(where, f"column {name!r}: row {r + 2} has only {len(row)} cells")
        cell = row[index].strip()
        if cell == "" or cell.lower() in {"nan", "na", "null", "none"}:
            values[r] = math.nan
            continue
        try:
            values[r] = float(cell)
        except ValueError:
            raise DataError(where, f"column {name!r}: row {r + 2}: {cell!r} is not a number") from None
    bad = ~np.isfinite(values)
    if np.any(bad):
        first = int(np.argmax(bad))
        count = int(np.count_nonzero(bad))
        raise DataError(
            where,
            f"column {name!r}: {count} NaN, infinite or empty value(s), the first at row {first + 2}"
            " (fill or cut the gap before diagnosing)",
        )
    return values


def read_measured(
    path: str | Path,
    input_names: Sequence[str],
    input_defaults: dict[str, float],
    required_inputs: Sequence[str],
    reading_names: Sequence[str],
) -> MeasuredRun:
    """Load and check one recorded run (module docstring lists the checks)."""
    file = Path(path)
    where = str(path)
    header, rows = _read_table(file)
    canonical = ["time_s", *input_names, *reading_names]
    for column in header:
        meant = unit_mismatch(column, canonical)
        if meant is not None:
            unit = canonical_signal(meant).unit
            raise DataError(
                where,
                f"column {column!r}: wrong unit in the name; the canonical signal is {meant!r} "
                f"(in {unit}): convert the column and name it so",
            )
    if "time_s" not in header:
        raise DataError(where, "column 'time_s': missing (a recorded run starts with time_s)")
    for name in required_inputs:
        if name not in header:
            raise DataError(where, f"column {name!r}: missing (the command {name} drives the model)")
    present = [name for name in reading_names if name in header]
    unknown = [column for column in header if column not in canonical]
    if not present:
        extra = f" (unknown columns: {', '.join(unknown)})" if unknown else ""
        raise DataError(
            where, f"no reading to compare: expected at least one of {', '.join(reading_names)}{extra}"
        )
    missing = {name: missing_reading(name, unknown) for name in reading_names if name not in header}
    if len(rows) < 50:
        raise DataError(where, f"only {len(rows)} rows: a run needs at least 50 samples")
    time_s = _column_values(where, "time_s", header.index("time_s"), rows)
    steps = np.diff(time_s)
    if np.any(steps <= 0.0):
        r = int(np.argmax(steps <= 0.0))
        raise DataError(
            where,
            f"column 'time_s': not increasing at row {r + 3} ({time_s[r + 1]:g} s after {time_s[r]:g} s)",
        )
    columns: dict[str, FloatArray] = {}
    defaulted: dict[str, float] = {}
    for name in input_names:
        if name in header:
            columns[name] = _column_values(where, name, header.index(name), rows)
        else:
            defaulted[name] = float(input_defaults.get(name, 0.0))
            columns[name] = np.full(len(rows), defaulted[name])
    readings = {name: _column_values(where, name, header.index(name), rows) for name in present}
    run = MeasuredRun(where, time_s, columns, readings, defaulted, missing_readings=missing)
    if defaulted:
        run.notes.append(
            "not logged, held constant: " + ", ".join(f"{k} = {v:g}" for k, v in defaulted.items())
        )
    return _uniform(run)


def missing_reading(name: str, unknown: Sequence[str]) -> str:
    """Why a reading is not compared: no column of its name, and the unknown column that may hold it
    (by spelling, or one that carries the reading's stem: ``load_force`` for ``force_N``)."""
    stem = canonical_signal(name).stem.lower()
    near = difflib.get_close_matches(name, unknown, n=1, cutoff=0.6)
    near += [c for c in unknown if c not in near and stem and stem in c.lower()]
    text = f"no column {name!r}"
    if near:
        text += f"; if {near[0]!r} holds it, name that column {name!r}"
    elif unknown:
        text += f" (columns not known here: {', '.join(unknown)})"
    return text


def _uniform(run: MeasuredRun) -> MeasuredRun:
    """Resample onto a uniform grid when the logger's sample times jitter by more than 5 %."""
    steps = np.diff(run.time_s)
    dt = float(np.median(steps))
    if float(np.max(np.abs(steps - dt))) <= 0.05 * dt:
        # small jitter: the samples are taken as uniform at the median step
        run.time_s = run.time_s[0] + dt * np.arange(run.n)
        return run
    grid = np.arange(run.time_s[0], run.time_s[-1] + 0.5 * dt, dt)
    resample = {k: np.interp(grid, run.time_s, v) for k, v in run.inputs.items()}
    readings = {k: np.interp(grid, run.time_s, v) for k, v in run.readings.items()}
    run.notes.append(f"irregular sample times: resampled to a uniform {dt * 1e3:g} ms grid")
    return MeasuredRun(
        run.path, grid, resample, readings, run.defaulted_inputs, run.notes, run.missing_readings
    )


def read_mts_raw(path: str | Path) -> dict[str, FloatArray]:
    """The MTS raw file as canonical signals (module docstring): time_s and the three channels."""
    where = str(path)
    try:
        with _open_text(Path(path)) as handle:
            lines = handle.read().splitlines()
    except FileNotFoundError:
        raise DataError(where, "file not found") from None
    interval = None
    for line in lines[:MTS_HEADER_LINES]:
        match = re.match(r"\s*Sampling Interval:\s*([0-9.eE+-]+)", line)
        if match:
            interval = float(match.group(1))
    if interval is None or interval <= 0.0:
        raise DataError(where, "header: no 'Sampling Interval:' line in the first 7 lines")
    channels: list[list[float]] = [[], [], []]
    for number, line in enumerate(lines[MTS_HEADER_LINES:], start=MTS_HEADER_LINES + 1):
        cells = line.split(",")
        if len(cells) < 5:
            if line.strip():
                raise DataError(where, f"line {number}: expected sample, time and 3 channels")
            continue
        try:
            for k in range(3):
                channels[k].append(float(cells[2 + k]))
        except ValueError:
            raise DataError(where, f"line {number}: a channel is not a number: {line.strip()!r}") from None
    n = len(channels[0])
    return {
        "time_s": interval * np.arange(n, dtype=np.float64),
        "position_cmd_mm": MTS_SCALES["position_cmd_mm"] * np.asarray(channels[2]),
        "position_mm": MTS_SCALES["position_mm"] * np.asarray(channels[0]),
        "force_N": MTS_SCALES["force_N"] * np.asarray(channels[1]),
    }


def convert_mts_raw(raw_path: str | Path, out_path: str | Path) -> int:
    """Write the canonical CSV (gzip when the name ends in .gz) of an MTS raw file; rows written."""
    signals = read_mts_raw(raw_path)
    header = ["time_s", "position_cmd_mm", "position_mm", "force_N"]
    table = np.column_stack([signals[name] for name in header])
    buffer = io.StringIO()
    buffer.write(",".join(header) + "\n")
    # the raw channels carry 4 decimals: 1 um of displacement, 0.98 N of force; 7 digits keep them
    np.savetxt(buffer, table, delimiter=",", fmt=["%.3f", "%.4f", "%.4f", "%.2f"])
    data = buffer.getvalue().encode("utf-8")
    target = Path(out_path)
    if target.suffix == ".gz":
        # mtime=0: the same raw file always gives the same bytes
        with open(target, "wb") as raw, gzip.GzipFile(fileobj=raw, mode="wb", mtime=0) as handle:
            handle.write(data)
    else:
        target.write_bytes(data)
    return int(table.shape[0])
