"""A batch run with a fault script: the scenario frame by frame through ``Solver.step``.

``hil-plant simulate --faults F`` cannot use the compiled batch loop (faults change inputs,
parameters and readings between frames), so it steps the same solver one frame at a time and calls
the injector's hooks where the plant loop would, in this order per frame ``k`` (t = k * frame_s)::

    readings of the state at t -> on_readings(t)   (the frame's first hook: the schedule moves to t)
    scenario inputs at t       -> on_commands(t)   (clipped into the model's input range)
    on_params(t)               -> a new parameter set when a plant fault changed one
    row k: t, the inputs applied, the readings as the sensors report them, active_faults
    step                       -> the state at t + frame_s

so row k has the layout of ``hil-plant simulate`` (inputs applied from t, readings at t), with the
readings after the sensor faults (what a controller would be told) and one more column,
``active_faults``. The last row holds the state at the end, with the last inputs. There is no bus
and no test bench: bus kinds and ``on_bench`` triggers are reported as not applicable and do
nothing; the rest of the schedule (their starts and ends included, marked ``applied: false``) runs
as in the loop. The status readings conditions may use are those of a running plant
(``plant_state`` 1, ``rx_timeout`` 0, ``overrun_count`` 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hil_plant.bus.plant_maps import PLANT_STATE_RUNNING
from hil_plant.config import PlantConfig
from hil_plant.faults.injector import FaultInjector
from hil_plant.models.base import FloatArray, ModelParams
from hil_plant.solver.simulate import Solver, steady_state

__all__ = ["BatchResult", "pad_effect_inputs", "simulate_with_faults"]

ACTIVE_FAULTS_COLUMN = "active_faults"


@dataclass
class BatchResult:
    """Rows of a faulted batch run and what the script did."""

    header: list[str]
    rows: FloatArray
    frames: int  # frames asked for
    frames_done: int  # frames integrated before the state became non-finite (== frames if none)
    refined_frames: int
    non_finite_commands: int = 0
    not_applicable: list[dict[str, Any]] = field(default_factory=list)

    @property
    def complete(self) -> bool:
        return self.frames_done == self.frames


def pad_effect_inputs(config: PlantConfig, inputs: FloatArray) -> FloatArray:
    """``inputs`` with a column at its default for each input the attached effects add (an
    ``effect`` entry's logged reference): a scenario written for the rig does not name them."""
    extra = config.model.n_inputs - inputs.shape[1]
    if extra <= 0:
        return inputs
    defaults = np.asarray(config.model.input_defaults[-extra:], dtype=np.float64)
    return np.hstack([inputs, np.tile(defaults, (inputs.shape[0], 1))])


def simulate_with_faults(
    config: PlantConfig,
    inputs: FloatArray,
    injector: FaultInjector,
    x0: FloatArray | None = None,
) -> BatchResult:
    """Run ``inputs`` (n_frames x n_inputs, the scenario's) through the model with the faults."""
    model = config.model
    frame_s = config.solver.frame_s
    inputs = np.atleast_2d(np.asarray(inputs, dtype=np.float64))
    n_frames = inputs.shape[0]
    if x0 is None:
        x0 = steady_state(model, config.params, inputs[0], frame_s=frame_s, substeps=config.solver.substeps)
    solver = Solver(model, config.params, frame_s, config.solver.substeps, config.solver.refresh_jacobian)
    x = np.array(x0, dtype=np.float64)

    injector.batch = True
    not_applicable = [
        {"id": entry.id, "label": entry.label, "kind": entry.kind_name, "reason": reason}
        for entry, reason in injector.script.not_applicable_without_bus()
    ]
    injector.on_start(config, 1.0 / frame_s)

    input_names = model.input_names
    output_names = model.output_names
    limits = model.input_limits
    header = ["time_s", *input_names, *output_names, ACTIVE_FAULTS_COLUMN]
    rows = np.full((n_frames + 1, len(header)), np.nan)
    applied: ModelParams = config.params
    u = np.array(inputs[0], dtype=np.float64)
    non_finite = 0
    done = n_frames

    def sensed(t_s: float, scenario_u: FloatArray) -> list[float]:
        readings: dict[str, float] = dict(
            zip(output_names, solver.readings(x, scenario_u).tolist(), strict=True)
        )
        readings["plant_state"] = PLANT_STATE_RUNNING
        readings["rx_timeout"] = 0
        readings["overrun_count"] = 0
        readings["active_faults"] = injector.active_fault_bits()
        hooked = injector.on_readings(t_s, readings)
        return [float(hooked.get(name, readings[name])) for name in output_names]

    for k in range(n_frames):
        t_s = k * frame_s
        shown = sensed(t_s, inputs[k])
        commands = dict(zip(input_names, inputs[k].tolist(), strict=True))
        commands = injector.on_commands(t_s, commands)
        for position, (name, (low, high)) in enumerate(zip(input_names, limits, strict=True)):
            value = float(commands.get(name, inputs[k, position]))
            if not math.isfinite(value):
                non_finite += 1
                value = float(inputs[k, position])
            u[position] = low if value < low else high if value > high else value
        params = injector.on_params(t_s)
        if params is not None and params is not applied:
            solver.set_params(params)
            applied = params
        rows[k, 0] = t_s
        rows[k, 1 : 1 + len(input_names)] = u
        rows[k, 1 + len(input_names) : -1] = shown
        rows[k, -1] = injector.active_fault_bits()
        if not solver.step(x, u):
            done = k
            break
    if done == n_frames:
        t_s = n_frames * frame_s
        rows[n_frames, 0] = t_s
        rows[n_frames, 1 : 1 + len(input_names)] = u
        rows[n_frames, 1 + len(input_names) : -1] = sensed(t_s, inputs[-1])
        rows[n_frames, -1] = injector.active_fault_bits()
    return BatchResult(
        header=header,
        rows=rows[: done + 1],
        frames=n_frames,
        frames_done=done,
        refined_frames=solver.refined_frames,
        non_finite_commands=non_finite,
        not_applicable=not_applicable,
    )
