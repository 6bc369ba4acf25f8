"""The solver as the rest of hil_plant uses it: a frame stepper for the real-time loop, and batch
``simulate()`` for faster-than-real-time runs, both on the same compiled ROS2 step.

Inputs are held constant over each frame (zero-order hold), as the loop holds the last decoded
command: a batch run and a real-time run of the same inputs give the same trajectory.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from hil_plant.models.base import FloatArray, ModelParams, PlantModel
from hil_plant.solver.rosenbrock import CompiledPlant, Workspace, specialise

DEFAULT_FRAME_S = 1.0e-3
DEFAULT_SUBSTEPS = 4

_compiled: dict[str, tuple[CompiledPlant, Any]] = {}


def compiled_for(model: PlantModel) -> tuple[CompiledPlant, Any]:
    """The plant's compiled functions and the entry point of its frame step, once per process.

    The entry point of the one signature the loop uses is called directly: numba's dispatch on the
    argument types costs more than the step itself.
    """
    if model.name not in _compiled:
        compiled = specialise(model.name, model.derivative, model.outputs)
        work = Workspace.for_model(model)
        x = np.asarray(model.state_scales, dtype=np.float64).copy()
        u = np.asarray(model.input_defaults, dtype=np.float64)
        p = model.params_type().to_array()
        compiled.step_frame(
            x, u, p, 1e-3, 1, True, work.matrix, work.pivots, work.pattern, work.column_group, work.vectors
        )
        entry = compiled.step_frame.overloads[compiled.step_frame.signatures[0]].entry_point
        _compiled[model.name] = (compiled, entry)
    return _compiled[model.name]


class Solver:
    """Advances one plant state by fixed frames; no allocation per frame."""

    def __init__(
        self,
        model: PlantModel,
        params: ModelParams,
        frame_s: float = DEFAULT_FRAME_S,
        substeps: int = DEFAULT_SUBSTEPS,
        refresh_jacobian: bool = True,
    ) -> None:
        if frame_s <= 0.0 or substeps < 1:
            raise ValueError("frame_s must be > 0 and substeps >= 1")
        self.model = model
        self.frame_s = float(frame_s)
        self.substeps = int(substeps)
        self.refresh_jacobian = bool(refresh_jacobian)
        self.p = params.to_array()
        self.params = params
        self._work = Workspace.for_model(model)
        self._compiled, self._step = compiled_for(model)
        self._readings = np.zeros(model.n_outputs)
        w = self._work
        # everything after (x, u) in the compiled step's signature; self.p is updated in place
        self._step_args = (
            self.p,
            self.frame_s,
            self.substeps,
            self.refresh_jacobian,
            w.matrix,
            w.pivots,
            w.pattern,
            w.column_group,
            w.vectors,
        )

    def set_params(self, params: ModelParams) -> None:
        """Change parameters between frames (faults, load changes) without a restart."""
        self.params = params
        self.p[:] = params.to_array()

    def step(self, x: FloatArray, u: FloatArray) -> bool:
        """Advance x by one frame in place; False when the state became non-finite."""
        return bool(self._step(x, u, *self._step_args))

    @property
    def refined_frames(self) -> int:
        """Frames redone with more sub-steps because their local error estimate was too large."""
        return self._work.refined_frames

    def readings(self, x: FloatArray, u: FloatArray) -> FloatArray:
        """Canonical readings at state x (a view of an internal buffer, overwritten next call)."""
        self._compiled.outputs(x, u, self.p, self._readings)
        return self._readings

    def run(self, x0: FloatArray, inputs: FloatArray) -> tuple[FloatArray, FloatArray, int]:
        """Batch: (states, readings, frames_done) for inputs of shape (n_frames, n_inputs)."""
        n_frames = inputs.shape[0]
        states = np.full((n_frames + 1, self.model.n_states), np.nan)
        readings = np.full((n_frames + 1, self.model.n_outputs), np.nan)
        done = self._compiled.simulate_frames(
            np.ascontiguousarray(x0, dtype=np.float64),
            np.ascontiguousarray(inputs, dtype=np.float64),
            *self._step_args,
            states,
            readings,
        )
        return states, readings, int(done)


@dataclass(frozen=True)
class SimulationResult:
    """A batch run: one row per frame boundary, time first."""

    time_s: FloatArray
    states: FloatArray
    readings: FloatArray
    inputs: FloatArray  # the input held over the frame that starts at each row (last row repeats)
    model: PlantModel
    frames_done: int
    refined_frames: int = 0  # frames the solver redid with more sub-steps (error estimate too large)

    def column(self, name: str) -> FloatArray:
        """A reading, input or state by its canonical name."""
        if name == "time_s":
            return self.time_s
        if name in self.model.output_names:
            return self.readings[:, self.model.output_names.index(name)]
        if name in self.model.input_names:
            return self.inputs[:, self.model.input_names.index(name)]
        if name in self.model.state_names:
            return self.states[:, self.model.state_names.index(name)]
        raise KeyError(name)

    def table(self) -> tuple[list[str], FloatArray]:
        """(header, rows): time_s, the commands, then the readings; the CSV layout."""
        header = ["time_s", *self.model.input_names, *self.model.output_names]
        rows = np.column_stack([self.time_s, self.inputs, self.readings])
        return header, rows


def simulate(
    model: PlantModel,
    params: ModelParams,
    inputs: FloatArray,
    x0: FloatArray | None = None,
    frame_s: float = DEFAULT_FRAME_S,
    substeps: int = DEFAULT_SUBSTEPS,
    refresh_jacobian: bool = True,
) -> SimulationResult:
    """Run len(inputs) frames from x0 (the steady state at the first input when None)."""
    inputs = np.atleast_2d(np.asarray(inputs, dtype=np.float64))
    if x0 is None:
        x0 = steady_state(model, params, inputs[0], frame_s=frame_s, substeps=substeps)
    solver = Solver(model, params, frame_s, substeps, refresh_jacobian)
    states, readings, done = solver.run(x0, inputs)
    n = inputs.shape[0]
    time_s = np.arange(n + 1) * frame_s
    held = np.vstack([inputs, inputs[-1:]])
    return SimulationResult(time_s, states, readings, held, model, done, solver.refined_frames)


def steady_state(
    model: PlantModel,
    params: ModelParams,
    u: FloatArray,
    settle_s: float = 2.0,
    frame_s: float = DEFAULT_FRAME_S,
    substeps: int = DEFAULT_SUBSTEPS,
    pinned: Mapping[int, float] | None = None,
) -> FloatArray:
    """The equilibrium of the free states at constant input u (angle and position held).

    ``pinned`` (state index -> value) holds more states at given values: the equilibrium of the
    others with those held, e.g. a run's first state with its measured pressures and speed.

    Settles by integration first (robust from any guess: the orifices and the Coulomb term make a
    Newton solve from far away unreliable), then polishes the free states with Newton's method
    (``newton_polish``).
    """
    u = np.asarray(u, dtype=np.float64)

    def guess() -> FloatArray:
        x = model.initial_guess(params, u).astype(np.float64)
        for index, value in (pinned or {}).items():
            x[index] = value
        return x

    x = guess()
    held = ~np.asarray(model.steady_free, dtype=bool)
    for index in pinned or {}:
        held[index] = True
    held_values = x[held].copy()
    solver = Solver(model, params, frame_s, substeps)
    for _ in range(round(settle_s / frame_s)):
        if not solver.step(x, u):
            x = guess()
            break
        x[held] = held_values
    free = ~held
    p = solver.p
    derivative = compiled_for(model)[0].derivative
    scales = np.asarray(model.state_scales)[free]

    def residual(z: FloatArray) -> Any:
        trial = x.copy()
        trial[free] = z * scales
        dxdt = np.empty(model.n_states)
        derivative(trial, u, p, dxdt)
        # scale each derivative by its state's scale so that pressures and the spool weigh alike
        return dxdt[free] / scales

    z0 = x[free] / scales
    z = newton_polish(residual, z0)
    if np.all(np.isfinite(z)) and np.linalg.norm(residual(z)) <= np.linalg.norm(residual(z0)):
        x = x.copy()
        x[free] = z * scales
    return x


def forward_jacobian(
    f: Any, x: FloatArray, f_x: FloatArray, steps: FloatArray, at: Sequence[int] | None = None
) -> FloatArray:
    """Forward differences of ``f`` at ``x`` (``f_x`` = f(x)): column k is
    (f(x + h_k e_i) - f_x) / h_k for the k-th index i of ``at`` (every index of ``x`` when None)."""
    indices = range(x.size) if at is None else at
    jacobian = np.empty((f_x.size, len(indices)))
    for k, (i, h) in enumerate(zip(indices, steps, strict=True)):
        shifted = x.copy()
        shifted[i] += h
        jacobian[:, k] = (np.asarray(f(shifted)) - f_x) / h
    return jacobian


def newton_polish(
    residual: Any, z0: FloatArray, step_tol: float = 1e-12, max_iterations: int = 50
) -> FloatArray:
    """A root of ``residual`` near ``z0``: Newton's method on a forward-difference Jacobian, each step
    halved until the residual's norm falls.

    A polish after settling by integration, so it starts close. The step is a least-squares one,
    because a closed valve or a state at rest leaves the Jacobian singular. Written here rather than
    taken from ``scipy.optimize``, because every plant start needs it: importing scipy's solvers
    costs about 0.6 s on the host beyond what numba loads anyway, and most of a minute in an
    emulated guest.
    """
    z = np.array(z0, dtype=np.float64)
    r = np.asarray(residual(z), dtype=np.float64)
    norm = float(np.linalg.norm(r))
    n = z.size
    for _ in range(max_iterations):
        if not np.isfinite(norm) or norm == 0.0:
            break
        jacobian = forward_jacobian(residual, z, r, 1e-7 * np.maximum(1.0, np.abs(z)))
        if not np.all(np.isfinite(jacobian)):
            break
        # States that nothing depends on and that depend on nothing (an effect's state at its null
        # value) are left out of the solve, so that attaching a null effect moves no bit.
        rows = np.any(jacobian != 0.0, axis=1)
        columns = np.any(jacobian != 0.0, axis=0)
        step = np.zeros(n)
        step[columns] = np.linalg.lstsq(jacobian[np.ix_(rows, columns)], -r[rows], rcond=None)[0]
        scale = 1.0
        while scale > 1e-4:
            trial = z + scale * step
            r_trial = np.asarray(residual(trial), dtype=np.float64)
            norm_trial = float(np.linalg.norm(r_trial))
            if np.isfinite(norm_trial) and norm_trial < norm:
                break
            scale *= 0.5
        else:
            break  # no step lowers the residual: as close as rounding allows
        moved = float(np.linalg.norm(trial - z))
        z, r, norm = trial, r_trial, norm_trial
        if moved <= step_tol * (float(np.linalg.norm(z)) + step_tol):
            break
    return z
