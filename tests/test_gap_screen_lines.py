"""The screen's spectral lines (ripple frequencies): found on the fit windows, refined on the whole
contiguous fit record to a small fraction of 1 / (record length), so that a fitted ripple stays in
phase over a run (hil_plant.gap.screen.spectral_lines)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from hil_plant.csv_io import write_csv
from hil_plant.gap.data import read_measured
from hil_plant.gap.evaluate import Evaluator, Window
from hil_plant.gap.plants import gap_plant
from hil_plant.gap.screen import spectral_lines
from hil_plant.rigs.hst.equations import HstParams

RIPPLE_HZ = 47.3  # between Welch bins of 0.977 Hz


def test_a_ripple_line_is_refined_on_the_whole_record(tmp_path: Path) -> None:
    plant = gap_plant("hst")
    n = 12_000
    time_s = np.arange(n) * 1e-3
    current_mA = np.where((time_s // 3.0) % 2 == 0, 4.0, 6.0)
    rows = np.column_stack([time_s, current_mA, np.full(n, 7.5e9), np.zeros(n), np.zeros(n)])
    path = tmp_path / "ripple.csv"
    write_csv(
        path, ["time_s", "valve_current_mA", "load_resistance_Nsm5", "p_motor_in_bar", "speed_rad_s"], rows
    )
    model = plant.model
    blank = read_measured(path, model.input_names, {}, plant.required_inputs, model.output_names)
    signals = ["p_motor_in_bar", "speed_rad_s"]
    # the "rig": the model with a 0.3 mA drive current ripple
    ripple = {"gap_current_sin_mA": 0.3, "gap_current_freq_Hz": RIPPLE_HZ}
    rig = Evaluator(plant, HstParams(), [blank], signals).run_readings(0, ripple)
    run = dataclasses.replace(blank, readings={s: rig[s] for s in signals})
    evaluator = Evaluator(plant, HstParams(), [run], signals)
    evaluator.set_reference({})
    windows = [Window(0, 1400, 3400, 1000), Window(0, 9400, 11_400, 9000)]  # scattered, 8 s apart
    record = [Window(0, 400, n, 0)]
    lines = spectral_lines(evaluator, windows, {}, record=record)
    assert lines, "the ripple's line is in the residual"
    # 1 / 11.6 s of record is 0.086 Hz; the refined line is well within a tenth of it
    assert abs(lines[0] - RIPPLE_HZ) < 0.005, lines
