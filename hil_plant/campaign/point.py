"""What one campaign point does, on whichever worker runs it: ``run_point(task) -> PointOutput``.

A ``PointTask`` carries everything the point needs as plain data (file paths, parameter values,
names), so it pickles to any Dask worker that has hil_plant installed and sees the same files.
Each kind of point runs the code its command runs, in simulated time:

``acceptance``
    ``hil-plant accept PLAN --controller C`` on the point's config (``hil_plant.acceptance``); the
    outputs are every criterion's value (``step3.recovery_time_s``, ``plan.pressure_limit_bar``),
    the count failed, and the worst criterion by value over limit. A failing point also returns
    its acceptance report's files (junit.xml, report.html with plots, results.json, trace.csv),
    which the client writes under ``DIR/points/<id>/``: workers need not share the client's disk.
``simulate``
    ``hil-plant simulate CONFIG --scenario S [--faults F]``; every reading summarised by its final,
    mean, min and max; it passes when the run stays finite to its end.
``diagnose``
    ``hil-plant diagnose CONFIG --measured ...`` (``hil_plant.gap``); it passes when the verdict is
    ``no_gap``; the outputs are the verdict, the first effect ranked and how far it shrinks the gap.

A point that raises records the error and fails; the campaign goes on. Each output records its run
(a fresh ``run_id``, the worker's host and process, start time and wall time): a resumed campaign
shows by them which points it ran again.
"""

from __future__ import annotations

import dataclasses
import math
import os
import socket
import tempfile
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hil_plant.errors import HilPlantError

if TYPE_CHECKING:
    from hil_plant.acceptance.runner import PlanResult
    from hil_plant.config import PlantConfig

__all__ = ["PointOutput", "PointTask", "run_point"]


@dataclass(frozen=True)
class PointTask:
    """One point, as a worker receives it."""

    point_id: str
    produce: str
    config: str | None
    case: tuple[str, ...]
    controller: str = ""
    faults: str | None = None
    params: dict[str, float] = field(default_factory=dict)
    plots: bool = True
    duration_s: float | None = None
    readings: tuple[str, ...] = ()
    held_out_fraction: float = 0.4


@dataclass
class PointOutput:
    """What a point gives back: its verdict, its outputs as scalars, and its report's files."""

    passed: bool
    outputs: dict[str, float | str | None]
    failures: list[str]
    run: dict[str, Any]
    error: str | None = None
    worst_ratio: float | None = None  # the worst criterion's value over its limit (> 1 fails)
    worst_criterion: str | None = None
    files: dict[str, bytes] = field(default_factory=dict)


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def _config(task: PointTask, base: PlantConfig | None = None) -> PlantConfig:
    from hil_plant.config import load_config

    config = load_config(task.config) if task.config is not None else base
    assert config is not None, "a point without a config of its own takes its plan's"
    return config.with_params(task.params, task.point_id) if task.params else config


def _acceptance(task: PointTask, output: PointOutput) -> None:
    from hil_plant.acceptance.plan import load_plan
    from hil_plant.acceptance.runner import run_plan
    from hil_plant.acceptance.session import HilSession

    plan = load_plan(task.case[0])
    config = _config(task, plan.config)
    injector = None
    if task.faults is not None:
        from hil_plant.faults import load_fault_script

        injector = load_fault_script(task.faults, config)
        config = injector.config  # the script's effects attached to the rig's equations
    plan = dataclasses.replace(plan, config=config)
    with HilSession(config, controller=task.controller, simulated_time=True, signal=plan.signal) as session:
        if injector is not None:
            session.hooks.attach(injector, 0.0, "campaign faults")
        result = run_plan(plan, session)
        result.summary = session.close()
    worst: tuple[float, str] | None = None
    for c in result.all_criteria:
        if not c.applicable:
            continue  # asks what the response never posed: neither a pass nor a failure
        where = "plan" if c.step_index is None else f"step{c.step_index + 1}"
        key = f"{where}.{c.name}"
        output.outputs[key] = _finite(c.value)
        if c.limit > 0.0:
            ratio = c.value / c.limit if math.isfinite(c.value) else math.inf
        else:
            ratio = 0.0 if c.passed else math.inf
        if worst is None or ratio > worst[0]:
            worst = (ratio, key)
        if not c.passed:
            output.failures.append(
                f"{key} {c.value:.4g} {c.unit} ({c.limit_text})".replace("nan", "undefined")
            )
    output.outputs["criteria_total"] = float(len(result.all_criteria))
    output.outputs["criteria_failed"] = float(len(result.failures))
    output.passed = result.passed
    if worst is not None:
        output.worst_ratio = _finite(worst[0])
        output.worst_criterion = worst[1]
    if not result.passed:
        output.files = _report_files(result, task.plots)


def _report_files(result: PlanResult, plots: bool) -> dict[str, bytes]:
    """The acceptance report of a failing point, as files by relative path."""
    from hil_plant.acceptance.report import write_plan_report

    with tempfile.TemporaryDirectory(prefix="hil_plant_point_") as folder:
        write_plan_report(result, folder, plots=plots)
        root = Path(folder)
        return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def _simulate(task: PointTask, output: PointOutput) -> None:
    import numpy as np

    from hil_plant.scenario import Scenario, load_scenario
    from hil_plant.solver import simulate

    config = _config(task)
    model = config.model
    if task.case:
        scenario = load_scenario(task.case[0], model, task.duration_s)
        if scenario.params:
            config = config.with_params({**scenario.params, **task.params}, task.case[0])
    else:
        scenario = Scenario(task.duration_s if task.duration_s is not None else 1.0)
    inputs = scenario.input_matrix(model, config.solver.frame_s, config.initial_inputs)
    if task.faults is not None:
        from hil_plant.faults import load_fault_script
        from hil_plant.faults.batch import pad_effect_inputs, simulate_with_faults

        injector = load_fault_script(task.faults, config)
        config = injector.config  # the script's effects attached, with their inputs at default
        batch = simulate_with_faults(config, pad_effect_inputs(config, inputs), injector)
        header, rows, complete = batch.header, batch.rows[: batch.frames_done + 1], batch.complete
    else:
        result = simulate(
            model, config.params, inputs, frame_s=config.solver.frame_s, substeps=config.solver.substeps
        )
        header, rows = result.table()
        rows = rows[: result.frames_done + 1]
        complete = result.frames_done >= inputs.shape[0]
    readings = task.readings or tuple(config.model.output_names)
    for name in readings:
        column = rows[:, header.index(name)]
        for stat, value in (
            ("final", column[-1]),
            ("mean", np.mean(column)),
            ("min", np.min(column)),
            ("max", np.max(column)),
        ):
            output.outputs[f"{name}.{stat}"] = _finite(float(value))
    output.outputs["simulated_s"] = float((rows.shape[0] - 1) * config.solver.frame_s)
    output.passed = bool(complete and np.all(np.isfinite(rows)))
    if not output.passed:
        output.failures.append(f"state became non-finite at t = {output.outputs['simulated_s']:.4f} s")


def _diagnose(task: PointTask, output: PointOutput) -> None:
    from hil_plant.gap.data import read_measured
    from hil_plant.gap.diagnosis import diagnose
    from hil_plant.gap.options import Options
    from hil_plant.gap.plants import gap_plant

    config = _config(task)
    plant = gap_plant(config.rig.name)
    model = config.model
    runs = [
        read_measured(
            path, model.input_names, config.initial_inputs, plant.required_inputs, model.output_names
        )
        for path in task.case
    ]
    options = Options(held_out_fraction=task.held_out_fraction, quiet=True, workers=1)
    data = diagnose(plant, config.params, runs, options, config.path).to_json()
    best = data["ranking"][0] if data["ranking"] else None
    output.outputs["verdict"] = data["verdict"]
    output.outputs["effect"] = best["effect"] if best else None
    output.outputs["shrink_pct"] = best["shrink_pct"] if best else None
    for signal, gap in data["gap_before"].items():
        output.outputs[f"{signal}.gap_before"] = gap
    output.passed = data["verdict"] == "no_gap"
    if not output.passed:
        output.failures.append(f"verdict {data['verdict']}" + (f": {best['effect']}" if best else ""))


RUNNERS = {"acceptance": _acceptance, "simulate": _simulate, "diagnose": _diagnose}


def run_point(task: PointTask) -> PointOutput:
    """Run one point (module docstring); an error is recorded, never raised."""
    started = time.time()
    clock = time.perf_counter()
    run = {
        "run_id": uuid.uuid4().hex,
        "host": socket.gethostname(),
        "pid": os.getpid(),
        "started_at": time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(started)),
    }
    output = PointOutput(False, {}, [], run)
    try:
        RUNNERS[task.produce](task, output)
    except HilPlantError as err:
        output.passed = False
        output.error = str(err)
    except Exception as err:  # one bad point must not end a campaign of hundreds
        output.passed = False
        output.error = f"{type(err).__name__}: {err}"
    run["wall_s"] = round(time.perf_counter() - clock, 3)
    return output
