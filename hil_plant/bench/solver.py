"""``hil-plant bench solver``: the fixed-step solver against scipy, timed in one run.

For each plant and one reference scenario it measures:

- the batch real-time factor (simulated seconds per wall second, one core),
- the cost of one 1 ms frame through ``Solver.step`` as the loop calls it (median and p99, us),
- the error of each against a tight Radau reference (rtol 1e-10), as the largest error of any
  reading in % of that reading's range over the scenario,
- scipy ``solve_ivp`` Radau and LSODA at the loosest tolerance (from 1e-3 down) whose error is at or
  below the fixed-step solver's: their wall time and the speed ratio, so that speed is compared at
  equal or better accuracy.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from hil_plant.config import config_dir, load_config, resolve_config
from hil_plant.models.base import FloatArray, PlantModel
from hil_plant.rigs import get_rig, rig_names
from hil_plant.scenario import load_scenario
from hil_plant.solver import Solver, steady_state
from hil_plant.solver.reference import reference_solution

# per rig (Rig.bench_scenarios): a piecewise-constant command (adaptive solvers coast between its few
# steps) and one that changes every frame, as a controller's output does (they must restart at every
# frame)
TOLERANCES = (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8)


def _error_pct(reference: FloatArray, candidate: FloatArray) -> float:
    span = np.ptp(reference, axis=0)
    floor = 1e-3 * np.max(np.abs(reference), axis=0) + 1e-9
    return float(100.0 * np.max(np.max(np.abs(candidate - reference), axis=0) / np.maximum(span, floor)))


def _best_of(repeats: int, fn: Any) -> tuple[float, Any]:
    best = float("inf")
    result = None
    for _ in range(repeats):
        started = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - started)
    return best, result


def _scipy_at_equal_accuracy(
    model: PlantModel,
    params: Any,
    inputs: FloatArray,
    x0: FloatArray,
    frame_s: float,
    target_pct: float,
    reference: FloatArray,
    method: str,
) -> dict[str, Any]:
    for rtol in TOLERANCES:
        wall, (_, readings) = _best_of(
            1,
            lambda rtol=rtol: reference_solution(
                model, params, inputs, x0, frame_s, method=method, rtol=rtol
            ),
        )
        error = _error_pct(reference, readings)
        if error <= target_pct:
            return {"rtol": rtol, "wall_s": round(wall, 4), "error_pct": round(error, 4)}
    return {
        "rtol": TOLERANCES[-1],
        "wall_s": round(wall, 4),
        "error_pct": round(error, 4),
        "note": "never reached",
    }


def bench_plant(plant: str, scenario_name: str, repeats: int = 3) -> dict[str, Any]:
    config = load_config(resolve_config(plant))
    model, params, solver_settings = config.model, config.params, config.solver
    scenario_path = Path(scenario_name)
    if not scenario_path.is_absolute():
        scenario_path = config_dir() / "scenarios" / scenario_name
    scenario = load_scenario(scenario_path, model)
    frame_s = solver_settings.frame_s
    inputs = scenario.input_matrix(model, frame_s, config.initial_inputs)
    x0 = steady_state(model, params, inputs[0], frame_s=frame_s, substeps=solver_settings.substeps)
    solver = Solver(model, params, frame_s, solver_settings.substeps, solver_settings.refresh_jacobian)
    solver.run(x0, inputs[:10])  # compile / load from cache outside the timing
    batch_wall, (_, readings, _) = _best_of(repeats, lambda: solver.run(x0, inputs))
    simulated_s = inputs.shape[0] * frame_s

    # the loop's call: one frame at a time from Python, timed per frame
    x = x0.copy()
    frame_ns = np.empty(inputs.shape[0], dtype=np.int64)
    for k in range(inputs.shape[0]):
        started = time.perf_counter_ns()
        solver.step(x, inputs[k])
        frame_ns[k] = time.perf_counter_ns() - started

    reference_wall, (_, reference) = _best_of(
        1, lambda: reference_solution(model, params, inputs, x0, frame_s, method="Radau", rtol=1e-10)
    )
    error = _error_pct(reference, readings)
    radau = _scipy_at_equal_accuracy(model, params, inputs, x0, frame_s, error, reference, "Radau")
    lsoda = _scipy_at_equal_accuracy(model, params, inputs, x0, frame_s, error, reference, "LSODA")
    return {
        "scenario": scenario_name,
        "simulated_s": simulated_s,
        "substeps": solver_settings.substeps,
        "jacobian": "per_substep" if solver_settings.refresh_jacobian else "per_frame",
        "batch_wall_s": round(batch_wall, 4),
        "real_time_factor": round(simulated_s / batch_wall, 1),
        "frame_cost_us": {
            "median": round(float(np.median(frame_ns)) / 1e3, 2),
            "p99": round(float(np.percentile(frame_ns, 99)) / 1e3, 2),
        },
        "error_pct_of_range": round(error, 4),
        "reference_radau_rtol_1e-10_wall_s": round(reference_wall, 3),
        "radau": {**radau, "speed_ratio": round(radau["wall_s"] / batch_wall, 1)},
        "lsoda": {**lsoda, "speed_ratio": round(lsoda["wall_s"] / batch_wall, 1)},
    }


def run_solver_bench(args: Any) -> dict[str, Any]:
    plants = getattr(args, "plants", None) or [name for name in rig_names() if get_rig(name).bench_scenarios]
    return {
        "bench": "solver",
        "plants": {
            plant: [bench_plant(plant, name) for name in get_rig(plant).bench_scenarios] for plant in plants
        },
    }
