"""``hil-plant plot``: a simulate CSV, a run's signals.csv and frame log (decoded through the DBC),
an acceptance trace.csv; one panel per unit, a real PNG, and bad input as ``error: <file>: <what>``."""

from __future__ import annotations

import csv
import itertools
import os
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest

from hil_plant.acceptance.session import Trace
from hil_plant.cli import main
from hil_plant.plot import load_series, plot_series, select_series, unit_of

_numbers = itertools.count()
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def run_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    log = tmp_path_factory.mktemp("run")
    channel = f"hil_plant_plot_{os.getpid()}_{next(_numbers)}"
    argv = ["run", "--channel", channel, "--simulated-time", "--duration", "0.5", "--log", str(log), "--json"]
    assert main(argv) == 0
    return log


def _png(path: Path) -> np.ndarray:
    assert path.read_bytes()[:8] == PNG_MAGIC
    image: np.ndarray = matplotlib.image.imread(path)
    return image


def test_units_from_canonical_names() -> None:
    assert [unit_of(n) for n in ("p_motor_in_bar", "speed_rad_s", "velocity_mm_s", "position_mm")] == [
        "bar",
        "rad/s",
        "mm/s",
        "mm",
    ]
    assert unit_of("plant_state") == "" and unit_of("load_resistance_Nsm5") == "N s/m^5"


def test_simulate_csv_to_png(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    csv_path = tmp_path / "run.csv"
    assert main(["simulate", "hst", "--duration", "0.3", "--out", str(csv_path)]) == 0
    png = tmp_path / "run.png"
    assert main(["plot", str(csv_path), "p_*", "speed_rad_s", "--out", str(png)]) == 0
    assert capsys.readouterr().out.endswith(f"{png}: 4 signals in 2 panels (bar, rad/s)\n")
    height, width = _png(png).shape[:2]
    assert width == 1000 and height >= 300
    series = select_series(load_series(csv_path), ["p_*", "speed_rad_s"], str(csv_path))
    figure = plot_series(series)
    bar, speed = figure.axes
    assert bar.get_ylabel() == "bar" and speed.get_ylabel() == "rad/s"
    assert [line.get_label() for line in bar.get_lines()] == [
        "p_motor_in_bar",
        "p_motor_out_bar",
        "p_pump_bar",
    ]
    assert speed.get_xlabel() == "time [s]"
    # the plotted data is the CSV's
    with open(csv_path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert speed.get_lines()[0].get_ydata()[-1] == pytest.approx(float(rows[-1]["speed_rad_s"]))


def test_frame_log_decoded_through_the_dbc(run_log: Path, tmp_path: Path) -> None:
    frames = run_log / "frames.log"
    series = {s.name: s for s in load_series(frames)}
    speed = series["HstFeedbackFast.Speed"]
    assert speed.unit == "rad/s" and series["HstFeedbackFast.PMotorIn"].unit == "bar"
    assert speed.time_s[0] == 0.0 and np.all(np.diff(speed.time_s) >= 0)
    # the speed the plant sent is the speed it logged, to the DBC's 0.02 rad/s resolution
    with open(run_log / "signals.csv", newline="") as handle:
        logged = [float(row["speed_rad_s"]) for row in csv.DictReader(handle)]
    assert speed.values[-1] == pytest.approx(logged[-1], abs=0.02)
    # by default the signals with a unit: no E2E CRC or counter
    default = select_series(list(series.values()), [], str(frames))
    assert not [s for s in default if s.name.endswith((".Crc", ".AliveCounter"))]
    # a signal without its message, when only one message has it
    (only,) = select_series(list(series.values()), ["Speed"], str(frames))
    assert only is speed
    png = tmp_path / "frames.png"
    assert main(["plot", str(frames), "--out", str(png)]) == 0
    _png(png)


def test_signals_csv_and_acceptance_trace(run_log: Path, tmp_path: Path) -> None:
    signals = load_series(run_log / "signals.csv")
    figure = plot_series(select_series(signals, ["valve_current_mA", "plant_state"], "signals.csv"))
    assert [ax.get_ylabel() for ax in figure.axes] == ["mA", "(no unit)"]
    # a trace as hil-plant accept --report writes it
    columns = {s.name: s.values for s in signals if s.name in ("speed_rad_s", "p_motor_in_bar")}
    time_s = signals[0].time_s
    trace_path = tmp_path / "trace.csv"
    Trace({"time_s": time_s, "setpoint": np.full_like(time_s, 50.0), **columns}).write_csv(trace_path)
    names = [s.name for s in select_series(load_series(trace_path), [], str(trace_path))]
    assert names == ["setpoint", "p_motor_in_bar", "speed_rad_s"]
    figure = plot_series(select_series(load_series(trace_path), [], str(trace_path)))
    assert [ax.get_ylabel() for ax in figure.axes] == ["(no unit)", "bar", "rad/s"]


@pytest.mark.parametrize(
    ("argv", "said"),
    [
        (
            ["{run}/signals.csv", "speed_rads"],
            "{run}/signals.csv: no signal 'speed_rads' (did you mean `speed_rad_s`?)",
        ),
        (["{run}/frames.log", "HstFeedbackFast.Sped"], "did you mean `HstFeedbackFast.Speed`?"),
        (["{run}/nothing.csv"], "{run}/nothing.csv: no such file"),
        (["{run}/summary.json"], "{run}/summary.json: neither a CSV with a time_s column"),
        # a DBC that is not the log's own decodes only the status frames, whose signals have no unit
        (
            ["{run}/frames.log", "--dbc", "{root}/examples/rotary_rig/rotary_rig/rotary_rig.dbc"],
            "{run}/frames.log: no signal with a unit to plot by default (found 6 without one: PlantStatus.",
        ),
    ],
)
def test_bad_input(argv: list[str], said: str, run_log: Path, capsys: pytest.CaptureFixture[str]) -> None:
    root = Path(__file__).resolve().parents[1]
    args = [a.format(run=run_log, root=root) for a in argv]
    assert main(["plot", *args, "--out", str(run_log / "x.png")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and said.format(run=run_log) in err and "Traceback" not in err
