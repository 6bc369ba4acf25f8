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
from hil_plant.gap.diagnosis import Diagnosis, Options, diagnose
from hil_plant.gap.plants import gap_plant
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
