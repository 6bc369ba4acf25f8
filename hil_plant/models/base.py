"""What every plant model provides: named states, inputs and outputs, and numba-compiled functions.

A plant follows the shape of python-control's nonlinear systems: ``derivative(x, u, p, dxdt)`` and
``outputs(x, u, p, y)`` are plain functions of the state x, the inputs u and a flat parameter array p,
compiled with numba, writing into preallocated arrays so the real-time step never allocates. The
parameters live in a frozen dataclass with SI units in the field names; ``to_array()`` packs them in
field order for the compiled functions.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ModelParams:
    """Base of the parameter dataclasses: packing for the compiled model and range checks."""

    # field name -> (low, high) inclusive bounds of physically meaningful values; subclasses fill it
    BOUNDS: ClassVar[dict[str, tuple[float, float]]] = {}

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def index(cls, name: str) -> int:
        """Position of a field in ``to_array()``; used as a compile-time constant by the models."""
        return cls.field_names().index(name)

    def to_array(self) -> FloatArray:
        return np.array([float(getattr(self, n)) for n in self.field_names()], dtype=np.float64)

    def problems(self) -> list[tuple[str, str]]:
        """(field, what is wrong) for every non-finite or out-of-bounds value; empty when sound."""
        found: list[tuple[str, str]] = []
        for name in self.field_names():
            value = getattr(self, name)
            if isinstance(value, bool):
                continue
            if not math.isfinite(float(value)):
                found.append((name, f"must be finite, got {value!r}"))
                continue
            low, high = self.BOUNDS.get(name, (-math.inf, math.inf))
            if not low <= float(value) <= high:
                found.append((name, f"{value!r} is outside the physical range [{low:g}, {high:g}]"))
        found.extend(self.relation_problems())
        return found

    def relation_problems(self) -> list[tuple[str, str]]:
        """Checks between fields (supply above boost, ...); subclasses override."""
        return []


@dataclass(frozen=True)
class PlantModel:
    """A plant: its signals by canonical name and its compiled equations."""

    name: str
    paper: str
    params_type: type[ModelParams]
    state_names: tuple[str, ...]
    # typical magnitude of each state: finite-difference steps of the Jacobian and error norms
    state_scales: tuple[float, ...]
    input_names: tuple[str, ...]
    input_defaults: tuple[float, ...]
    # inclusive (low, high) of each input that the model accepts; the envelope of the plant
    input_limits: tuple[tuple[float, float], ...]
    output_names: tuple[str, ...]
    derivative: Any  # numba dispatcher: (x, u, p, dxdt) -> None
    outputs: Any  # numba dispatcher: (x, u, p, y) -> None
    initial_guess: Callable[[ModelParams, FloatArray], FloatArray]
    # states that steady_state() solves for; the others (angle, position) stay where they start
    steady_free: tuple[bool, ...]
    # lowest physical value of each state (-inf where none): the solver projects onto it after each
    # sub-step, so a linearised step across a cavitating volume cannot leave a pressure below vacuum
    state_lower_bounds: tuple[float, ...] = ()
    # for each state j, the derivatives f_i that may depend on it (empty: dense); tests check it
    jacobian_rows: tuple[tuple[int, ...], ...] = ()

    @property
    def n_states(self) -> int:
        return len(self.state_names)

    @property
    def n_inputs(self) -> int:
        return len(self.input_names)

    @property
    def n_outputs(self) -> int:
        return len(self.output_names)

    def input_vector(self, values: dict[str, float] | None = None) -> FloatArray:
        u = np.array(self.input_defaults, dtype=np.float64)
        for name, value in (values or {}).items():
            u[self.input_names.index(name)] = value
        return u

    def evaluate_outputs(self, x: FloatArray, u: FloatArray, p: FloatArray) -> FloatArray:
        y = np.empty(self.n_outputs)
        self.outputs(x, u, p, y)
        return y

    def evaluate_derivative(self, x: FloatArray, u: FloatArray, p: FloatArray) -> FloatArray:
        dxdt = np.empty(self.n_states)
        self.derivative(x, u, p, dxdt)
        return dxdt
