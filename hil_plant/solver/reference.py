"""A tight-tolerance reference solution of the same equations with scipy ``solve_ivp``.

Used by the tests and by ``hil-plant bench solver`` to measure the fixed-step solver's error. The
inputs are held over each frame exactly as in the real-time loop; the integration restarts at every
frame boundary where an input changes, so the implicit solver never steps across a discontinuity.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from hil_plant.models.base import FloatArray, ModelParams, PlantModel


def reference_solution(
    model: PlantModel,
    params: ModelParams,
    inputs: FloatArray,
    x0: FloatArray,
    frame_s: float,
    method: str = "Radau",
    rtol: float = 1.0e-9,
) -> tuple[FloatArray, FloatArray]:
    """(states, readings) at every frame boundary (len(inputs) + 1 rows), like ``Solver.run``."""
    inputs = np.asarray(inputs, dtype=np.float64)
    n_frames = inputs.shape[0]
    p = params.to_array()
    atol = rtol * np.asarray(model.state_scales, dtype=np.float64)
    states = np.empty((n_frames + 1, model.n_states))
    states[0] = x0
    changes = [0] + [k for k in range(1, n_frames) if np.any(inputs[k] != inputs[k - 1])] + [n_frames]
    x = np.asarray(x0, dtype=np.float64).copy()
    dxdt = np.empty(model.n_states)
    for start, stop in itertools.pairwise(changes):
        u = inputs[start].copy()

        def rhs(_t: float, state: FloatArray, u: FloatArray = u) -> Any:
            model.derivative(np.ascontiguousarray(state), u, p, dxdt)
            return dxdt.copy()

        t_eval = np.arange(start, stop + 1) * frame_s
        solution = solve_ivp(
            rhs, (t_eval[0], t_eval[-1]), x, method=method, t_eval=t_eval, rtol=rtol, atol=atol
        )
        if not solution.success:
            raise RuntimeError(f"reference {method} failed: {solution.message}")
        states[start + 1 : stop + 1] = solution.y[:, 1:].T
        x = solution.y[:, -1].copy()
    readings = np.empty((n_frames + 1, model.n_outputs))
    for k in range(n_frames + 1):
        readings[k] = model.evaluate_outputs(states[k], inputs[min(k, n_frames - 1)], p)
    return states, readings
