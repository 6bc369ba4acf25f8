"""Scenarios: command inputs as waveforms over time, for batch runs and acceptance steps.

A scenario file (YAML)::

    duration_s: 2.0
    inputs:
      valve_current_mA: {kind: step, initial: 3.0, final: 8.0, at_s: 0.5}
      load_resistance_Nsm5: {kind: constant, value: 5.0e9}
    params: {J_kgm2: 0.003}          # optional parameter overrides

Waveform kinds and their keys (times in s, values in the input's own unit):

| kind | keys |
|---|---|
| constant | value |
| step | initial, final, at_s |
| square | low, high, period_s, [duty=0.5], [start_s=0] (low before start_s) |
| ramp | initial, final, start_s, end_s |
| sine | amplitude, frequency_hz, [offset=0], [phase_deg=0] |
| chirp | amplitude, f0_hz, f1_hz, [offset=0], [start_s=0], [sweep_s=duration], [method=linear/logarithmic] |
| multisine | amplitude, frequencies_hz (list), [offset=0], [seed=0] (Schroeder phases; peak = amplitude) |
| prbs | low, high, bit_s, [order=9], [seed=1] (maximum-length LFSR sequence) |
| table | points: [[t, v], ...] (t increasing), [interpolation=linear/hold] |

Inputs a scenario leaves out keep the config's ``initial`` value (or the plant's default).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hil_plant.errors import ConfigError
from hil_plant.models.base import FloatArray, PlantModel
from hil_plant.yaml_io import Section, as_number, load_yaml

WaveformFn = Callable[[FloatArray], FloatArray]

# LFSR feedback taps (Fibonacci form, 1-based bit positions) of maximum-length sequences
_PRBS_TAPS: dict[int, tuple[int, int]] = {
    5: (5, 3),
    6: (6, 5),
    7: (7, 6),
    9: (9, 5),
    10: (10, 7),
    11: (11, 9),
    15: (15, 14),
    17: (17, 14),
}

KIND_KEYS: dict[str, tuple[set[str], set[str]]] = {
    # kind: (required keys, optional keys)
    "constant": ({"value"}, set()),
    "step": ({"initial", "final", "at_s"}, set()),
    "square": ({"low", "high", "period_s"}, {"duty", "start_s"}),
    "ramp": ({"initial", "final", "start_s", "end_s"}, set()),
    "sine": ({"amplitude", "frequency_hz"}, {"offset", "phase_deg"}),
    "chirp": ({"amplitude", "f0_hz", "f1_hz"}, {"offset", "start_s", "sweep_s", "method"}),
    "multisine": ({"amplitude", "frequencies_hz"}, {"offset", "seed"}),
    "prbs": ({"low", "high", "bit_s"}, {"order", "seed"}),
    "table": ({"points"}, {"interpolation"}),
}


def prbs_bits(order: int, seed: int, count: int) -> FloatArray:
    """``count`` bits (0/1) of the maximum-length LFSR sequence of the given order."""
    tap_a, tap_b = _PRBS_TAPS[order]
    state = seed & ((1 << order) - 1) or 1
    bits = np.empty(count)
    for i in range(count):
        bits[i] = state & 1
        feedback = ((state >> (order - tap_a)) ^ (state >> (order - tap_b))) & 1
        state = (state >> 1) | (feedback << (order - 1))
    return bits


def _constant(value: float) -> WaveformFn:
    return lambda t: np.full_like(t, value)


def _waveform(spec: Section, duration_s: float) -> WaveformFn:
    kind = spec.string("kind", choices=tuple(KIND_KEYS))
    required, optional = KIND_KEYS[kind]
    spec.check_keys(required | optional | {"kind"}, required)
    num = spec.number
    if kind == "constant":
        return _constant(num("value"))
    if kind == "step":
        initial, final, at_s = num("initial"), num("final"), num("at_s", low=0.0)
        return lambda t: np.where(t >= at_s - 1e-12, final, initial)
    if kind == "square":
        low, high = num("low"), num("high")
        period = num("period_s", low=0.0, low_inclusive=False)
        duty = num("duty", 0.5, low=0.0, high=1.0)
        start = num("start_s", 0.0, low=0.0)

        def square(t: FloatArray) -> FloatArray:
            phase = np.mod(t - start + 1e-12, period) / period
            return np.where((t >= start - 1e-12) & (phase < duty), high, low)

        return square
    if kind == "ramp":
        initial, final = num("initial"), num("final")
        start, end = num("start_s", low=0.0), num("end_s", low=0.0)
        if end <= start:
            raise spec.error("end_s", f"must be after start_s ({start:g} s)")
        return lambda t: initial + (final - initial) * np.clip((t - start) / (end - start), 0.0, 1.0)
    if kind == "sine":
        amplitude, freq = num("amplitude"), num("frequency_hz", low=0.0)
        offset, phase = num("offset", 0.0), math.radians(num("phase_deg", 0.0))
        return lambda t: offset + amplitude * np.sin(2.0 * math.pi * freq * t + phase)
    if kind == "chirp":
        amplitude = num("amplitude")
        f0, f1 = num("f0_hz", low=0.0), num("f1_hz", low=0.0)
        offset, start = num("offset", 0.0), num("start_s", 0.0, low=0.0)
        sweep = num("sweep_s", max(duration_s - start, 1e-9), low=0.0, low_inclusive=False)
        method = spec.string("method", "linear", choices=("linear", "logarithmic"))
        if method == "logarithmic" and (f0 <= 0.0 or f1 <= 0.0):
            raise spec.error("f0_hz", "a logarithmic chirp needs f0_hz and f1_hz above zero")

        def chirp(t: FloatArray) -> FloatArray:
            tau = np.clip(t - start, 0.0, sweep)
            if method == "linear":
                phase = 2.0 * math.pi * (f0 * tau + 0.5 * (f1 - f0) / sweep * tau**2)
            else:
                ratio = f1 / f0
                if abs(ratio - 1.0) < 1e-12:
                    phase = 2.0 * math.pi * f0 * tau
                else:
                    k = math.log(ratio) / sweep
                    phase = 2.0 * math.pi * f0 * (np.exp(k * tau) - 1.0) / k
            return np.where(t >= start, offset + amplitude * np.sin(phase), offset)

        return chirp
    if kind == "multisine":
        amplitude, offset = num("amplitude"), num("offset", 0.0)
        raw = spec.data["frequencies_hz"]
        if not isinstance(raw, list) or not raw:
            raise spec.error("frequencies_hz", "must be a non-empty list of frequencies")
        freqs = np.array(
            [as_number(f, spec.error, f"frequencies_hz[{i}]", low=0.0) for i, f in enumerate(raw)]
        )
        seed = spec.integer("seed", 0)
        n = len(freqs)
        # Schroeder phases keep the crest factor low; the seed rotates them for independent runs
        phases = -math.pi * np.arange(1, n + 1) * np.arange(n) / n + seed * 0.7
        grid = np.linspace(0.0, max(duration_s, 1e-3), 20001)
        peak = float(np.max(np.abs(np.sin(2 * math.pi * np.outer(grid, freqs) + phases).sum(axis=1))))
        scale = amplitude / peak if peak > 0 else 0.0
        return lambda t: offset + scale * np.sin(2 * math.pi * np.outer(t, freqs) + phases).sum(axis=1)
    if kind == "prbs":
        low, high = num("low"), num("high")
        bit_s = num("bit_s", low=0.0, low_inclusive=False)
        order = spec.integer("order", 9, low=5, high=17)
        if order not in _PRBS_TAPS:
            raise spec.error("order", f"must be one of {', '.join(map(str, sorted(_PRBS_TAPS)))}")
        seed = spec.integer("seed", 1, low=1)
        count = math.ceil(duration_s / bit_s) + 2
        bits = prbs_bits(order, seed, count)
        return lambda t: np.where(bits[np.minimum((t / bit_s + 1e-9).astype(int), count - 1)] > 0, high, low)
    # table
    raw_points = spec.data["points"]
    if not isinstance(raw_points, list) or len(raw_points) < 1:
        raise spec.error("points", "must be a list of [t, value] pairs")
    times, values = [], []
    for i, pair in enumerate(raw_points):
        if not isinstance(pair, list | tuple) or len(pair) != 2:
            raise spec.error(f"points[{i}]", f"must be a [t, value] pair, got {pair!r}")
        times.append(as_number(pair[0], spec.error, f"points[{i}][0]", low=0.0))
        values.append(as_number(pair[1], spec.error, f"points[{i}][1]"))
    if any(b <= a for a, b in itertools.pairwise(times)):
        raise spec.error("points", "times must increase strictly")
    interpolation = spec.string("interpolation", "linear", choices=("linear", "hold"))
    t_arr, v_arr = np.array(times), np.array(values)
    if interpolation == "linear":
        return lambda t: np.interp(t, t_arr, v_arr)
    return lambda t: v_arr[np.clip(np.searchsorted(t_arr, t + 1e-12, side="right") - 1, 0, len(v_arr) - 1)]


@dataclass(frozen=True)
class Scenario:
    """Waveforms by input name, a duration and parameter overrides."""

    duration_s: float
    waveforms: dict[str, WaveformFn] = field(default_factory=dict)
    params: dict[str, Any] = field(default_factory=dict)
    source: str = ""

    def input_matrix(self, model: PlantModel, frame_s: float, base: dict[str, float]) -> FloatArray:
        """Inputs of every frame, shape (n_frames, n_inputs), sampled at the frame starts."""
        n_frames = max(1, round(self.duration_s / frame_s))
        t = np.arange(n_frames, dtype=np.float64) * frame_s
        u = np.tile(model.input_vector(base), (n_frames, 1))
        for name, fn in self.waveforms.items():
            column = np.asarray(fn(t), dtype=np.float64)
            u[:, model.input_names.index(name)] = column
        return u


def parse_scenario(
    data: Any, model: PlantModel, file: str, duration_override: float | None = None
) -> Scenario:
    root = Section(data, file)
    root.check_keys({"duration_s", "inputs", "params", "description"})
    duration = (
        duration_override
        if duration_override is not None
        else root.number("duration_s", 1.0, low=0.0, high=1.0e6, low_inclusive=False)
    )
    inputs = root.section("inputs")
    inputs.check_keys(set(model.input_names))
    waveforms = {}
    for name in inputs.data:
        waveforms[name] = _waveform(inputs.section(name), duration)
    params = root.data.get("params") or {}
    if not isinstance(params, dict):
        raise root.error("params", "must be a mapping")
    scenario = Scenario(duration, waveforms, params, file)
    # evaluate once so that a waveform that yields a value outside the plant's limits fails at load
    probe = scenario.input_matrix(model, min(1e-3, duration), {})
    for j, name in enumerate(model.input_names):
        if name not in waveforms:
            continue
        low, high = model.input_limits[j]
        column = probe[:, j]
        if not np.all(np.isfinite(column)):
            raise inputs.error(name, "waveform gives non-finite values")
        if column.min() < low or column.max() > high:
            raise inputs.error(name, f"waveform leaves the input's range [{low:g}, {high:g}]")
    return scenario


def load_scenario(path: str | Path, model: PlantModel, duration_override: float | None = None) -> Scenario:
    return parse_scenario(load_yaml(path), model, str(path), duration_override)


def constant_scenario(duration_s: float) -> Scenario:
    return Scenario(duration_s)


def apply_set_options(
    scenario: Scenario, model: PlantModel, assignments: list[str]
) -> tuple[Scenario, dict[str, str]]:
    """Apply ``--set name=value`` options: inputs become constants, ``params.X=v`` overrides X.

    Returns the new scenario and the parameter overrides (as strings, checked by the config).
    """
    waveforms = dict(scenario.waveforms)
    params: dict[str, str] = {}
    for item in assignments:
        if "=" not in item:
            raise ConfigError("--set", f"{item!r}: expected key=value")
        key, _, raw = item.partition("=")
        key = key.strip()
        if key.startswith("params."):
            params[key.removeprefix("params.")] = raw.strip()
            continue
        if key not in model.input_names:
            raise ConfigError(
                "--set",
                f"{key}: not an input of plant {model.name} (inputs: {', '.join(model.input_names)}; "
                "parameters as params.NAME)",
            )
        index = model.input_names.index(key)
        low, high = model.input_limits[index]

        def err(k: str, what: str) -> ConfigError:
            return ConfigError("--set", f"{k}: {what}")

        value = as_number(raw.strip(), err, key, low, high)
        waveforms[key] = _constant(value)
    return Scenario(scenario.duration_s, waveforms, {**scenario.params, **params}, scenario.source), params
