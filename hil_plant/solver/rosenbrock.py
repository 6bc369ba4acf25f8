"""Fixed-step, fixed-cost, stiff-stable integration: the Rosenbrock-W method ROS34PW2.

Method (Rang & Angermann 2005, ROS34PW2: 4 stages, order 3, L-stable, stiffly accurate), written in
the transformed variables u_i of Hairer & Wanner (IV.7), step tau, inputs held over the frame::

    W = I - gamma tau J                               J: Jacobian of f at x_n
    W u_i = gamma tau f(x_n + sum_{j<i} a_ij u_j) + gamma sum_{j<i} c_ij u_j,   i = 1..4
    x_{n+1} = x_n + sum_i m_i u_i

with gamma = 0.435866521508459 and (a, c, m) = (alpha Gamma^-1, diag(1/gamma) - Gamma^-1,
b Gamma^-1) computed from the published (alpha, Gamma, b) at import. One Jacobian (by forward
differences over groups of structurally independent columns: one evaluation of f per group, plus
one) and one LU of the n x n matrix W per sub-step (or, with
``refresh_jacobian`` off, per frame, reused by its sub-steps: a W-method tolerates a Jacobian that is
not exact), then three more evaluations and four triangular solves per sub-step. The cost per frame
is fixed and nothing allocates: all arrays live in a workspace made once.

A frame whose embedded error estimate (the stages' second-order solution against the third-order
one) exceeds 1 % of (|x| + scale) in any state is redone once from its start with 8 times the
sub-steps, and counted. Smooth operation never triggers it; a violent transient from a state far
from equilibrium (a wide-open valve against a draining port) does, and then costs up to 9 frames'
worth instead of blowing up the plant.

Why this method: the hst pump plenum has a pole at Kpp/Rpl (2e4 1/s at Rpl = 5e9, 1e6 1/s at
Kpp = 1e15, Rpl = 1e9) and the orifices are steep near zero pressure drop; explicit Euler at 1 kHz
blows up there, an implicit Newton loop has a variable cost. A linearly implicit method needs no
iteration; L-stability damps the stiff modes instead of ringing like the trapezoidal rule; stiff
accuracy keeps the quasi-algebraic pressures (the pump plenum) on their slow manifold; order 3 keeps
the error of the fast spool and pressure transients after a command step small at a few sub-steps.
A second-order method (ROS2) needed about four times the sub-steps for the same error here.
"""

from __future__ import annotations

import hashlib
import inspect
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit

from hil_plant.models.base import FloatArray, PlantModel
from hil_plant.models.compose import copy_function


def _transformed_tableau() -> tuple[float, FloatArray, FloatArray, FloatArray, FloatArray]:
    """(gamma, a, c, m, e) of ROS34PW2 in Hairer-Wanner transformed form; e = m - m_embedded."""
    gamma = 0.43586652150845900
    big_gamma = np.array(
        [
            [gamma, 0.0, 0.0, 0.0],
            [-0.87173304301691801, gamma, 0.0, 0.0],
            [-0.90338057013044082, 0.054180672388095326, gamma, 0.0],
            [0.24212380706095346, -1.2232505839045147, 0.54526025533510214, gamma],
        ]
    )
    alpha = np.array(
        [
            [0.0, 0.0, 0.0, 0.0],
            [0.87173304301691801, 0.0, 0.0, 0.0],
            [0.84457060015369423, -0.11299064236484185, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
        ]
    )
    weights = np.array([0.24212380706095346, -1.2232505839045147, 1.5452602553351020, 0.43586652150845900])
    # the embedded second-order solution (b hat) of the same stages: the difference of the two
    # estimates the local error of a sub-step
    embedded = np.array([0.37810903145819369, -0.096042292212423178, 0.5, 0.2179332607542295])
    inverse = np.linalg.inv(big_gamma)
    a = np.tril(alpha @ inverse, -1)
    c = np.tril(np.diag(1.0 / np.diag(big_gamma)) - inverse, -1)
    m = weights @ inverse
    e = (weights - embedded) @ inverse
    contiguous = np.ascontiguousarray
    return gamma, contiguous(a), contiguous(c), contiguous(m), contiguous(e)


GAMMA, TABLEAU_A, TABLEAU_C, TABLEAU_M, TABLEAU_E = _transformed_tableau()
# A frame whose estimated local error exceeds this fraction of (|x| + scale) in any state is redone
# from its start with REFINE_FACTOR times the sub-steps: a violent transient (a wide-open valve
# against a cavitating port) can carry the linearised step far off, and a bounded retry costs less
# than a plant that blows up. Smooth frames never come near it, so their cost stays fixed.
REFINE_TOLERANCE = 0.01
REFINE_FACTOR = 8
FRAME_START_ROW = 8
COUNTER_ROW = 9
STAGE_ROW = 10
STAGES = 4
# forward-difference step relative to max(|x_j|, scale_j): about sqrt(machine epsilon)
FD_RELATIVE_STEP = 1.0e-7


@njit(cache=True)
def lu_factor_inplace(matrix: FloatArray, pivots: Any) -> None:
    """LU with partial pivoting of a small dense matrix, in place (Doolittle, row swaps)."""
    n = matrix.shape[0]
    for col in range(n):
        best = col
        best_abs = abs(matrix[col, col])
        for row in range(col + 1, n):
            value = abs(matrix[row, col])
            if value > best_abs:
                best = row
                best_abs = value
        pivots[col] = best
        if best != col:
            for k in range(n):
                tmp = matrix[col, k]
                matrix[col, k] = matrix[best, k]
                matrix[best, k] = tmp
        pivot = matrix[col, col]
        if pivot == 0.0:
            continue  # singular column: the solve yields inf/nan and the caller sees a non-finite state
        inverse_pivot = 1.0 / pivot
        for row in range(col + 1, n):
            factor = matrix[row, col] * inverse_pivot
            matrix[row, col] = factor
            for k in range(col + 1, n):
                matrix[row, k] -= factor * matrix[col, k]


@njit(cache=True)
def lu_solve_row(
    lu: FloatArray, pivots: Any, inverse_diagonal: FloatArray, rows: FloatArray, row: int
) -> None:
    """Solve LU z = P rows[row] in place for factors from ``lu_factor_inplace``, given 1/diag(U).

    It indexes the 2-D workspace directly instead of taking a view of the row, and multiplies by the
    reciprocal diagonal: the solve runs four times per sub-step.
    """
    n = lu.shape[0]
    for i in range(n):
        j = pivots[i]
        if j != i:
            tmp = rows[row, i]
            rows[row, i] = rows[row, j]
            rows[row, j] = tmp
    for i in range(n):
        acc = rows[row, i]
        for k in range(i):
            acc -= lu[i, k] * rows[row, k]
        rows[row, i] = acc
    for i in range(n - 1, -1, -1):
        acc = rows[row, i]
        for k in range(i + 1, n):
            acc -= lu[i, k] * rows[row, k]
        rows[row, i] = acc * inverse_diagonal[i]


@dataclass(frozen=True)
class Workspace:
    """Preallocated arrays of one stepper: W matrix, pivots, the sparsity pattern and stage vectors."""

    matrix: FloatArray
    pivots: Any
    # pattern[i, j] = 1 where f_i may depend on x_j; columns of one group share no row, so one
    # evaluation of f with all of them perturbed gives all their Jacobian columns
    pattern: FloatArray
    column_group: Any
    # rows: f0, f1, x_stage, scales, lower bounds, saved x, delta, 1/diag(U), frame start, counters
    # (column 0: frames refined), then the stages
    vectors: FloatArray

    @property
    def refined_frames(self) -> int:
        """Frames redone with more sub-steps because their error estimate was too large."""
        return int(self.vectors[COUNTER_ROW, 0])

    @classmethod
    def for_model(cls, model: PlantModel) -> Workspace:
        n = model.n_states
        vectors = np.zeros((STAGE_ROW + STAGES, n))
        vectors[3, :] = np.asarray(model.state_scales, dtype=np.float64)
        vectors[4, :] = np.asarray(model.state_lower_bounds or [-np.inf] * n, dtype=np.float64)
        pattern = np.ones((n, n))
        if model.jacobian_rows:
            pattern[:, :] = 0.0
            for column, rows in enumerate(model.jacobian_rows):
                pattern[list(rows), column] = 1.0
        return cls(np.zeros((n, n)), np.zeros(n, dtype=np.int64), pattern, color_columns(pattern), vectors)


def color_columns(pattern: FloatArray) -> Any:
    """Greedy grouping of Jacobian columns whose non-zero rows do not overlap (Curtis-Powell-Reid)."""
    n = pattern.shape[1]
    group = np.full(n, -1, dtype=np.int64)
    used_rows: list[np.ndarray] = []
    for column in range(n):
        rows = pattern[:, column] > 0.0
        for g, taken in enumerate(used_rows):
            if not np.any(taken & rows):
                group[column] = g
                taken |= rows
                break
        else:
            group[column] = len(used_rows)
            used_rows.append(rows.copy())
    return group


# The frame step and the batch loop are templates: ``specialise()`` compiles one copy per plant with
# that plant's ``derivative`` and ``outputs`` bound as globals, so numba inlines the model into the
# step. Each copy has its own name, which carries a hash of the model sources, so numba's on-disk cache
# serves it across processes and is never stale after a model edit. (Passing the model functions as
# arguments also works, but numba then cannot cache the result and dispatches slowly on each call.)
derivative: Any = None
outputs: Any = None
advance: Any = None


def advance_template(
    x: FloatArray,
    u: FloatArray,
    p: FloatArray,
    frame_s: float,
    substeps: int,
    refresh_jacobian: bool,
    matrix: FloatArray,
    pivots: Any,
    pattern: FloatArray,
    column_group: Any,
    vectors: FloatArray,
) -> float:
    """Advance x by frame_s in ``substeps`` sub-steps; returns the largest estimated local error of
    a sub-step as a fraction of (|x| + scale), over all states."""
    n = x.shape[0]
    tau = frame_s / substeps
    f0 = vectors[0]
    f1 = vectors[1]
    x_stage = vectors[2]
    scales = vectors[3]
    lower = vectors[4]
    saved = vectors[5]
    delta = vectors[6]
    inverse_diagonal = vectors[7]
    worst = 0.0
    for step in range(substeps):
        if step == 0 or refresh_jacobian:
            # Jacobian by forward differences; W = I - gamma tau J factored in place. Without a
            # refresh the frame's first W serves every sub-step: a W-method stays consistent with a
            # Jacobian that is not exact, but a valve that opens mid-frame (a dead band, a flow
            # reversal) is then seen late, so the default refreshes it every sub-step.
            derivative(x, u, p, f0)
            n_groups = 0
            for j in range(n):
                n_groups = max(n_groups, column_group[j] + 1)
            for g in range(n_groups):
                for j in range(n):
                    if column_group[j] == g:
                        saved[j] = x[j]
                        delta[j] = FD_RELATIVE_STEP * max(abs(x[j]), scales[j])
                        x[j] = saved[j] + delta[j]
                derivative(x, u, p, f1)
                for j in range(n):
                    if column_group[j] == g:
                        x[j] = saved[j]
                        # one division per column: divisions dominate the cost of a small system
                        column_scale = -GAMMA * tau / delta[j]
                        for i in range(n):
                            matrix[i, j] = column_scale * pattern[i, j] * (f1[i] - f0[i])
                        matrix[j, j] += 1.0
            lu_factor_inplace(matrix, pivots)
            for i in range(n):
                # a singular W (a state run away) gives an infinite solve, and the frame a
                # non-finite state the caller counts: numba raises on a division by zero
                pivot = matrix[i, i]
                inverse_diagonal[i] = 1.0 / pivot if pivot != 0.0 else math.inf
        else:
            derivative(x, u, p, f0)
        for stage in range(STAGES):
            row = STAGE_ROW + stage
            if stage == 0:
                for i in range(n):
                    f1[i] = f0[i]
            else:
                for i in range(n):
                    acc = x[i]
                    for j in range(stage):
                        acc += TABLEAU_A[stage, j] * vectors[STAGE_ROW + j, i]
                    x_stage[i] = acc
                derivative(x_stage, u, p, f1)
            for i in range(n):
                acc = GAMMA * tau * f1[i]
                for j in range(stage):
                    acc += GAMMA * TABLEAU_C[stage, j] * vectors[STAGE_ROW + j, i]
                vectors[row, i] = acc
            lu_solve_row(matrix, pivots, inverse_diagonal, vectors, row)
        for i in range(n):
            acc = x[i]
            error = 0.0
            for j in range(STAGES):
                acc += TABLEAU_M[j] * vectors[STAGE_ROW + j, i]
                error += TABLEAU_E[j] * vectors[STAGE_ROW + j, i]
            ratio = abs(error) / (abs(x[i]) + scales[i])
            if not ratio <= worst:  # NaN counts as the worst
                worst = ratio
            x[i] = max(acc, lower[i])
    return worst


def step_frame_template(
    x: FloatArray,
    u: FloatArray,
    p: FloatArray,
    frame_s: float,
    substeps: int,
    refresh_jacobian: bool,
    matrix: FloatArray,
    pivots: Any,
    pattern: FloatArray,
    column_group: Any,
    vectors: FloatArray,
) -> bool:
    n = x.shape[0]
    for i in range(n):
        vectors[FRAME_START_ROW, i] = x[i]
    worst = advance(
        x, u, p, frame_s, substeps, refresh_jacobian, matrix, pivots, pattern, column_group, vectors
    )
    if not worst <= REFINE_TOLERANCE:
        for i in range(n):
            x[i] = vectors[FRAME_START_ROW, i]
        vectors[COUNTER_ROW, 0] += 1.0
        advance(
            x, u, p, frame_s, substeps * REFINE_FACTOR, True, matrix, pivots, pattern, column_group, vectors
        )
    for i in range(n):  # noqa: SIM110 - numba compiles this loop, not a generator
        if not math.isfinite(x[i]):
            return False
    return True


def simulate_frames_template(
    x0: FloatArray,
    inputs: FloatArray,
    p: FloatArray,
    frame_s: float,
    substeps: int,
    refresh_jacobian: bool,
    matrix: FloatArray,
    pivots: Any,
    pattern: FloatArray,
    column_group: Any,
    vectors: FloatArray,
    states: FloatArray,
    readings: FloatArray,
) -> int:
    n_frames = inputs.shape[0]
    x = x0.copy()
    for k in range(n_frames):
        u = inputs[k]
        states[k, :] = x
        outputs(x, u, p, readings[k])
        if not step_frame(
            x, u, p, frame_s, substeps, refresh_jacobian, matrix, pivots, pattern, column_group, vectors
        ):
            return k
    states[n_frames, :] = x
    outputs(x, inputs[n_frames - 1], p, readings[n_frames])
    return n_frames


step_frame: Any = None  # bound per plant in the specialised copy of simulate_frames_template


@dataclass(frozen=True)
class CompiledPlant:
    """The compiled frame step, batch loop, derivative and outputs of one plant."""

    step_frame: Any
    simulate_frames: Any
    derivative: Any
    outputs: Any


def _source_hash(*functions: Any) -> str:
    """A hash of the model components, the effects' forms and the shipped rigs' equations, and of
    the packages that define ``functions`` (a rig's equations in a package of its own).

    For a rig from outside, every module in the folder of its equations counts, not only the file
    of the derivative: its equations call effect forms and helpers in sibling modules, and an edit
    to any of them must compile afresh.
    """
    package = Path(__file__).resolve().parent.parent
    sources = [(package / folder).glob("**/*.py") for folder in ("models", "effects", "rigs")]
    paths = sorted(path for found in sources for path in found)
    outside: set[Path] = set()
    for function in functions:
        source = inspect.getsourcefile(getattr(function, "py_func", function))
        if source is None or not Path(source).is_file():
            continue
        folder = Path(source).resolve().parent
        if not folder.is_relative_to(package):
            outside.update(folder.glob("**/*.py"))
    paths.extend(sorted(outside - set(paths)))
    digest = hashlib.sha256()
    for path in paths:
        name = path.relative_to(package) if path.is_relative_to(package) else path.name
        digest.update(str(name).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:12]


def _cached_copy(function: Any, name: str) -> Any:
    """A numba function cached on disk under ``name``, from a plain or numba-decorated function.

    numba's cache of a function is invalidated only by edits to that function's own file, not to
    the files of the functions it calls; the model's derivative calls component functions in other
    modules, and the frame step (this file) calls the derivative. The copies here carry a hash of
    every component source and of the rig's equations in their name instead, so an edit to any of
    them compiles afresh, and an unchanged model loads from the cache in any process.
    """
    python_function = getattr(function, "py_func", function)
    return njit(cache=True)(copy_function(python_function, name, {}))


def specialise(plant_name: str, plant_derivative: Any, plant_outputs: Any) -> CompiledPlant:
    """Compile (or load from numba's cache) the frame step and batch loop of one plant."""
    tag = f"{plant_name}_{_source_hash(plant_derivative, plant_outputs)}"
    cached_derivative = _cached_copy(plant_derivative, f"derivative__{tag}")
    cached_outputs = _cached_copy(plant_outputs, f"outputs__{tag}")
    bindings = {"derivative": cached_derivative, "outputs": cached_outputs}
    bindings["advance"] = njit(cache=True)(copy_function(advance_template, f"advance__{tag}", bindings))
    step = njit(cache=True)(copy_function(step_frame_template, f"step_frame__{tag}", bindings))
    bindings["step_frame"] = step
    batch = njit(cache=True)(copy_function(simulate_frames_template, f"simulate_frames__{tag}", bindings))
    return CompiledPlant(step, batch, cached_derivative, cached_outputs)
