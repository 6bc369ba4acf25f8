"""Simulation runs for the reproduction: a shipped plant config with parameter variants, driven by
scenario waveforms, on the same model, solver and frame settings as ``hil-plant simulate``.

Every run starts at the steady state of its first input (``simulate()`` with ``x0=None``), as the
papers' responses start from a steady operating point. The cylinder needs one step more:
``steady_state()`` holds its piston still without balancing the force on it (with the critical-centre
valve shut, its null leakage leaves p1 = p2 = ps/2, a net 370 N on the piston), so its runs start
after a pre-roll of the rig's ``Reproduction.preroll_s`` at the first input, where the piston has
settled into the slow creep the null leakage really gives.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.optimize

from hil_plant.config import load_config, resolve_config
from hil_plant.errors import HilPlantError
from hil_plant.models.base import FloatArray, ModelParams, PlantModel
from hil_plant.scenario import parse_scenario
from hil_plant.solver import SimulationResult, simulate, steady_state


class ReproduceError(HilPlantError):
    """A reproduction run failed (the state became non-finite, an operating point was not found)."""


@dataclass(frozen=True)
class Plant:
    """A plant config ready to run: model, parameters, solver settings and its initial inputs."""

    name: str
    config_path: str
    model: PlantModel
    params: ModelParams
    frame_s: float
    substeps: int
    base_inputs: dict[str, float]
    preroll_s: float = 0.0

    @classmethod
    def load(cls, name: str) -> Plant:
        """The shipped config of plant ``name`` ('hst' or 'cylinder')."""
        path = resolve_config(name)
        config = load_config(path)
        reproduction = config.rig.reproduce
        return cls(
            name,
            str(path),
            config.model,
            config.params,
            config.solver.frame_s,
            config.solver.substeps,
            dict(config.initial_inputs),
            reproduction.preroll_s if reproduction is not None else 0.0,
        )

    def variant(self, **changes: Any) -> Plant:
        """The same plant with some parameters replaced (checked against their physical bounds)."""
        params = dataclasses.replace(self.params, **changes)
        problems = params.problems()
        if problems:
            field, what = problems[0]
            raise ReproduceError(f"reproduce: {self.name} variant: {field}: {what}")
        return dataclasses.replace(self, params=params)

    def run(self, duration_s: float, inputs: dict[str, Any]) -> SimulationResult:
        """Simulate ``duration_s`` of plant time; ``inputs`` maps input names to scenario waveforms.

        A waveform is a scenario mapping (``{"kind": "step", ...}``) or a plain number (a constant).
        Inputs left out keep the config's initial value.
        """
        waveforms = {
            name: spec if isinstance(spec, dict) else {"kind": "constant", "value": float(spec)}
            for name, spec in inputs.items()
        }
        scenario = parse_scenario(
            {"duration_s": duration_s, "inputs": waveforms}, self.model, f"reproduce ({self.name})"
        )
        matrix = scenario.input_matrix(self.model, self.frame_s, self.base_inputs)
        x0 = None
        if self.preroll_s > 0.0:
            frames = max(1, round(self.preroll_s / self.frame_s))
            settle = self._simulate(np.repeat(matrix[:1], frames, axis=0), None)
            x0 = settle.states[-1].copy()
        return self._simulate(matrix, x0)

    def _simulate(self, matrix: FloatArray, x0: FloatArray | None) -> SimulationResult:
        result = simulate(self.model, self.params, matrix, x0, frame_s=self.frame_s, substeps=self.substeps)
        if result.frames_done < matrix.shape[0]:
            raise ReproduceError(
                f"reproduce: {self.name}: state became non-finite at "
                f"t = {result.frames_done * self.frame_s:.4f} s"
            )
        return result

    def steady_readings(self, inputs: dict[str, float]) -> dict[str, float]:
        """Readings (and inputs) at the steady state of constant inputs, by canonical name."""
        result = self.run(5.0 * self.frame_s, dict(inputs))
        names = (*self.model.input_names, *self.model.output_names)
        return {name: float(result.column(name)[-1]) for name in names}

    def input_vector(self, inputs: dict[str, float]) -> FloatArray:
        return self.model.input_vector({**self.base_inputs, **inputs})

    def steady_state(self, inputs: dict[str, float]) -> FloatArray:
        return steady_state(
            self.model, self.params, self.input_vector(inputs), frame_s=self.frame_s, substeps=self.substeps
        )

    def input_for_reading(
        self,
        input_name: str,
        reading: str,
        target: float,
        bracket: tuple[float, float],
        other_inputs: dict[str, float],
    ) -> float:
        """The constant input value whose steady state gives ``reading == target`` (a root solve).

        This selects an operating point the paper names (e.g. the current that runs the motor at
        85 rad/s); it adjusts the input, never a model parameter.
        """
        index = self.model.state_names.index(reading) if reading in self.model.state_names else -1

        def miss(value: float) -> float:
            inputs = {**other_inputs, input_name: value}
            if index >= 0:
                return float(self.steady_state(inputs)[index]) - target
            return self.steady_readings(inputs)[reading] - target

        low, high = bracket
        if miss(low) * miss(high) > 0.0:
            raise ReproduceError(
                f"reproduce: {self.name}: no {input_name} in [{low:g}, {high:g}] gives {reading} = {target:g}"
            )
        return float(scipy.optimize.brentq(miss, low, high, xtol=1e-5))


def step_wave(initial: float, final: float, at_s: float) -> dict[str, Any]:
    return {"kind": "step", "initial": initial, "final": final, "at_s": at_s}


def window(result: SimulationResult, name: str, start_s: float, end_s: float) -> FloatArray:
    """The samples of a column with start_s <= t < end_s."""
    t = result.time_s
    return np.asarray(result.column(name)[(t >= start_s - 1e-12) & (t < end_s - 1e-12)])
