"""The diagnosis on the cylinder rig: runs from the cylinder gap plant itself, open loop around
mid-stroke, with transducer noise. Not a blind test (the library's own forms make the data); it
checks that the pipeline reproduces an integrating plant: a clean rig has no gap, and a dead band is
named and fitted. A fit window at the start of a run once let the piston travel under the first
valve command, so that a clean run came out 'unexplained'."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hil_plant.gap.data import MeasuredRun
from hil_plant.gap.diagnosis import diagnose
from hil_plant.gap.evaluate import Evaluator, Window
from hil_plant.gap.options import Options
from hil_plant.gap.plants import gap_plant
from hil_plant.gap.result import Diagnosis
from hil_plant.gap.screen import screen
from hil_plant.models.base import ModelParams
from hil_plant.rigs.cylinder.effects import library
from hil_plant.rigs.cylinder.equations import CylinderParams
from hil_plant.solver.simulate import Solver, steady_state

DT_S = 1.0e-3
NOISE = {"position_mm": 0.01, "velocity_mm_s": 0.5}  # others: 0.05 (bar, % of spool stroke)

# the cylinder rig with every effect of its library attached (hil_plant.rigs.cylinder.effects)
CYLINDER_GAP = library().model


def _command(n: int, kind: str, rng: np.random.Generator) -> np.ndarray:
    t = np.arange(n) * DT_S
    if kind == "steps":
        command = np.zeros(n)
        k = 0
        while k < n:
            hold = int(rng.uniform(0.15, 0.5) / DT_S)
            command[k : k + hold] = rng.uniform(-3.0, 3.0)
            k += hold
        return command - np.mean(command)  # no net travel: the piston stays off its stops
    return 2.5 * np.sin(2.0 * np.pi * (0.5 * t + 1.5 / t[-1] * t * t))


def _run(kind: str, n: int, params: ModelParams, seed: int) -> MeasuredRun:
    rng = np.random.default_rng(seed)
    u = np.zeros((n, len(CYLINDER_GAP.input_names)))
    u[:, CYLINDER_GAP.input_names.index("valve_cmd_pct")] = _command(n, kind, rng)
    u[:, CYLINDER_GAP.input_names.index("load_mass_kg")] = 10.0
    u[:, CYLINDER_GAP.input_names.index("position_setpoint_mm")] = 100.0
    x0 = steady_state(CYLINDER_GAP, params, u[0])
    _, readings, done = Solver(CYLINDER_GAP, params, DT_S, 2).run(x0, u)
    assert done == n
    measured = {
        s: readings[:n, i] + rng.normal(0.0, NOISE.get(s, 0.05), n)
        for i, s in enumerate(CYLINDER_GAP.output_names)
    }
    inputs = {name: u[:, j].copy() for j, name in enumerate(CYLINDER_GAP.input_names)}
    return MeasuredRun(kind, np.arange(n, dtype=np.float64) * DT_S, inputs, measured)


def _diagnose(**changes: float) -> Diagnosis:
    rig = dataclasses.replace(CYLINDER_GAP.params_type(), **changes)
    runs = [_run("steps", 12000, rig, 1), _run("sweep", 8000, rig, 2)]
    position = runs[0].readings["position_mm"]
    assert position.min() > 20.0 and position.max() < 180.0  # off the end stops
    return diagnose(gap_plant("cylinder"), CylinderParams(), runs, Options(quiet=True, workers=1))


def test_a_clean_cylinder_rig_has_no_gap() -> None:
    result = _diagnose()
    assert result.verdict == "no_gap", (result.gap_nominal_refit, [e.name for e in result.ranking])
    # the re-fit keeps the known parameters where they are on data the model fits
    nominal = CylinderParams()
    assert result.nominal_refit["coulomb_N"] == pytest.approx(nominal.coulomb_N, rel=0.05)
    assert result.nominal_refit["viscous_Ns_m"] == pytest.approx(nominal.viscous_Ns_m, rel=0.05)


def test_a_cylinder_valve_dead_band_is_named_and_fitted() -> None:
    result = _diagnose(gap_dead_band_frac=0.015)
    assert result.verdict == "explained"
    first = result.ranking[0]
    assert first.effects[0] == "valve_dead_band"
    assert first.params["gap_dead_band_frac"] == pytest.approx(0.015, rel=0.25)
    assert first.closed_excess_pct > 80.0


def test_a_cylinder_off_its_config_within_its_tolerances_has_no_gap() -> None:
    # oil 4 % softer than the config says (its hoses, the air it holds), a bore 0.3 % larger and a
    # rod side 0.3 % smaller than drawn: nothing is wrong with this rig, and the re-fit must say so
    nominal = CylinderParams()
    truth = {
        "bulk_modulus_Pa": 0.96 * nominal.bulk_modulus_Pa,
        "A1_m2": 1.003 * nominal.A1_m2,
        "A2_m2": 0.997 * nominal.A2_m2,
    }
    result = _diagnose(**truth)
    assert result.verdict == "no_gap", (result.gap_nominal_refit, [e.name for e in result.ranking])
    # and it takes the oil's stiffness at least half-way from the config towards the rig's
    fitted, true = result.nominal_refit["bulk_modulus_Pa"], truth["bulk_modulus_Pa"]
    assert abs(fitted - true) < 0.5 * abs(nominal.bulk_modulus_Pa - true)


def test_the_screen_starts_a_fit_where_it_simulated_the_other_magnitudes_at_null() -> None:
    # a worn piston seal; the leakage effect has two magnitudes (cross-port conductance, a factor on
    # the valve's null leakage), probed one at a time with the other at its null. The fit starts from
    # the screen's candidate and takes a parameter the candidate leaves out at its initial value, its
    # first probe: left out, the null leakage started at ten times its value, where the model is
    # worse than without any effect; the candidate carries it at its null, as the screen simulated
    rig = dataclasses.replace(CYLINDER_GAP.params_type(), **{"gap_cross_leak_m3_s_Pa": 1.0e-11})
    runs = [_run("steps", 6000, rig, 3)]
    plant = gap_plant("cylinder")
    evaluator = Evaluator(plant, CylinderParams(), runs, ["p_a_bar", "p_b_bar", "position_mm"])
    evaluator.set_reference({})
    windows = [Window(0, 1400, 3400, 1000), Window(0, 3900, 5900, 3500)]
    effect = plant.effects["leakage_change"]
    (candidate,) = screen(evaluator, windows, [], {}, [effect], hold_nominal=True)
    assert candidate.explained > 0.5, candidate
    weights = evaluator.window_weights(windows)

    def cost(values: dict[str, float]) -> float:
        r = evaluator.residual_vector(windows, values, weights)
        return float(r @ r)

    # where the fit starts: each fitted parameter from the candidate, else its initial value
    start = {p.name: candidate.start.get(p.name, p.initial()) for p in effect.params}
    assert start["gap_null_leak_factor"] == 1.0
    # the screen's own point: nearly all of the gap gone (0.5 % of it left; from the null leakage
    # at its probe, 60 %)
    assert cost(start) < 0.05 * cost({}), (cost(start), cost({}))
