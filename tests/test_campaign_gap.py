"""The gap diagnosis's fits on the campaign engine: what travels to a Dask worker.

A fit on a worker needs the diagnosis's ``Evaluator``: it pickles as what builds it again (the rig's
name, the given parameters, the runs and the reference state), since the parameter class the
effects compose is made at run time. Rebuilt, it simulates exactly what the original does.
"""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np

from hil_plant.cli import main
from hil_plant.config import load_config, resolve_config
from hil_plant.gap.data import read_measured
from hil_plant.gap.evaluate import Evaluator
from hil_plant.gap.plants import gap_plant

ROOT = Path(__file__).resolve().parents[1]


def test_an_evaluator_pickles_to_one_that_simulates_the_same(tmp_path: Path) -> None:
    log = tmp_path / "run.csv"
    scenario = ROOT / "configs" / "scenarios" / "hst_current_step.yaml"
    assert (
        main(
            ["simulate", "hst", "--scenario", str(scenario), "--duration", "0.8", "--out", str(log), "--json"]
        )
        == 0
    )
    config = load_config(resolve_config("hst"))
    plant = gap_plant("hst")
    model = config.model
    run = read_measured(
        log, model.input_names, config.initial_inputs, plant.required_inputs, model.output_names
    )
    signals = ["speed_rad_s", "p_motor_in_bar"]
    evaluator = Evaluator(plant, config.params, [run], signals)
    evaluator.set_reference({"J_kgm2": 0.015})
    evaluator.gap_scale["speed_rad_s"] = 0.25
    copy = pickle.loads(pickle.dumps(evaluator))
    assert type(copy.params).__name__ == type(evaluator.params).__name__  # composed anew, same form
    assert copy.gap_scale == evaluator.gap_scale
    np.testing.assert_array_equal(copy.reference_states[0], evaluator.reference_states[0])
    values = {"J_kgm2": 0.012, "Rl_Nms_rad": 0.02}
    ours, theirs = evaluator.run_readings(0, values), copy.run_readings(0, values)
    for signal in signals:
        np.testing.assert_array_equal(theirs[signal], ours[signal])
    assert not np.allclose(ours["speed_rad_s"], evaluator.run_readings(0, {})["speed_rad_s"])


def test_a_pickled_evaluator_keeps_the_readings_its_runs_start_from(tmp_path: Path) -> None:
    # a withheld reading must not pin the start on a worker either (Evaluator's start_readings)
    log = tmp_path / "run.csv"
    scenario = ROOT / "configs" / "scenarios" / "hst_current_step.yaml"
    argv = ["simulate", "hst", "--scenario", str(scenario), "--duration", "0.3", "--out", str(log), "--json"]
    assert main(argv) == 0
    config = load_config(resolve_config("hst"))
    plant = gap_plant("hst")
    model = config.model
    run = read_measured(
        log, model.input_names, config.initial_inputs, plant.required_inputs, model.output_names
    )
    evaluator = Evaluator(plant, config.params, [run], ["speed_rad_s"], start_readings=["p_pump_bar"])
    copy = pickle.loads(pickle.dumps(evaluator))
    assert copy._start_readings == ("p_pump_bar",)
    np.testing.assert_array_equal(
        copy.initial_state(0, copy.base), evaluator.initial_state(0, evaluator.base)
    )
