"""Simulating the augmented plant on recorded runs, for any values of its fitted parameters.

The diagnosis asks one question thousands of times: "with these parameter values, what would the
readings have been?". :class:`Evaluator` answers it on one compiled plant (the augmented model of
``hil_plant.gap.plants``), changing only the flat parameter array, in two forms:

- a whole run from its first state (the held-out evaluation, the localisation): the states its
  first samples measure (``GapPlant.start_readings``: pressures, speed, position) solved so that the
  model's readings there equal the measured ones (each a line fitted to its first ``START_SAMPLES``
  samples and read at the first; through the model's outputs, so a transducer offset among the
  parameters is taken off) and held, the others at their equilibrium with those held at the first
  inputs (the spool at the first command), and a force an effect's state carries (seal bristles)
  at what holds the measured speed steady (``compose.Balance``). A run may start anywhere: at the
  drive enable with the shaft still, mid-motion, settled. A compared integrator (the piston's
  position) is set where the data has it again every ``INTEGRATOR_HORIZON_S``, as a fit window's
  is at its start: run open loop for seconds, a position carries every speed error before it;
- fit windows: short stretches of a run, each started from the state the reference trajectory had a
  warm-up time before the window (``GapPlant.warmup_s``), so a fit simulates seconds, not minutes.
  The warm-up lets the states settle to the new parameters before the comparison starts; the
  measured states it cannot settle (integrators: the piston's position) start where the data has
  them there, as a run's first state does, not where the reference has drifted to, and are set
  where the data has them again at the first compared sample, so that what a candidate's warm-up
  integrated (a slip placed otherwise) is not charged again at every sample of the window.

A log sampled slower than the fits' step (``GapPlant.fit_step_s``, 1 ms) is integrated in as many
sub-steps per sample as keep each within it, and each sample interval's inputs are the mean of the
samples either side of it where an input is smooth, and where it jumps the share of the interval
after the jump that the readings' response shows (``Evaluator.substeps_for``, ``data.interval_inputs``).

Output effects (``sensor_delay``, ``sensor_bias_gain``) are applied to the simulated readings after
the simulation; their parameters are named ``delay:<signal>`` (s), ``gain:<signal>`` (1) and
``bias:<signal>`` (the signal's unit). A simulation is cached by the plant parameter values, so a
fit that moves only output parameters simulates nothing.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections import OrderedDict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from hil_plant.effects.sensor_bias_gain import calibrated
from hil_plant.effects.sensor_delay import delayed
from hil_plant.gap.data import MeasuredRun, interval_inputs
from hil_plant.gap.metrics import signal_range
from hil_plant.gap.plants import RUN_TIME, GapPlant
from hil_plant.models.base import FloatArray, ModelParams
from hil_plant.solver.simulate import Solver, compiled_for, forward_jacobian, steady_state

OUTPUT_KINDS = ("delay", "gain", "bias")
# samples a run's first state is estimated from: a line through them, read at the first, has less
# noise than one sample (0.6 of its variance) and follows a start in a transient, which their mean
# would lag by two samples
START_SAMPLES = 5
# a whole run's integrators (the piston's position) are set where the data has them this often: run
# open loop for seconds, a position carries every speed error before it, and one slip of a
# stick-slip rig placed a few milliseconds apart would be charged at every later sample, though the
# speed reading has charged it already; as long as a fit window (``Options.window_s``)
INTEGRATOR_HORIZON_S = 2.0


@dataclass(frozen=True)
class _StartPlan:
    """A run's first samples: (state, output, measured value) to solve, (state, leader, factor) to
    copy; ``readings`` names the reading of each solved state, for a window's start elsewhere."""

    solved: list[tuple[int, int, float]]
    followers: list[tuple[int, int, float]]
    readings: tuple[str, ...] = ()


def measured_at(values: FloatArray, sample: int) -> float:
    """A reading at a sample: a line through ``START_SAMPLES`` samples from there, read at the
    first (nan where they are not all finite)."""
    stretch = values[sample : sample + START_SAMPLES]
    if stretch.size == 0 or not np.all(np.isfinite(stretch)):
        return math.nan
    if stretch.size < 2:
        return float(stretch[0])
    _slope, intercept = np.polyfit(np.arange(stretch.size, dtype=np.float64), stretch, 1)
    return float(intercept)


@dataclass(frozen=True)
class Window:
    """Samples start:stop of run ``run`` are compared; the simulation starts at ``warm``."""

    run: int
    start: int
    stop: int
    warm: int

    @property
    def n(self) -> int:
        return self.stop - self.start


@dataclass(frozen=True)
class Segment:
    """Samples start:stop of a run, for metrics (the held-out part, a regime's stretch)."""

    run: int
    start: int
    stop: int


def split_output_values(values: Mapping[str, float]) -> tuple[dict[str, float], dict[str, float]]:
    """(plant parameters, output-effect parameters) of a set of values."""
    plant = {k: v for k, v in values.items() if ":" not in k}
    output = {k: v for k, v in values.items() if ":" in k}
    return plant, output


def apply_output_effects(
    readings: dict[str, FloatArray], output_values: Mapping[str, float], dt_s: float
) -> dict[str, FloatArray]:
    """Readings seen through the sensors' delay, gain and offset."""
    if not output_values:
        return readings
    seen = {}
    for signal, series in readings.items():
        delay = output_values.get(f"delay:{signal}", 0.0)
        gain = output_values.get(f"gain:{signal}", 1.0)
        bias = output_values.get(f"bias:{signal}", 0.0)
        value = delayed(series, delay, dt_s) if delay > 0.0 else series
        seen[signal] = calibrated(value, gain, bias) if (gain != 1.0 or bias != 0.0) else value
    return seen


class Evaluator:
    """Simulates the augmented plant of ``plant`` on ``runs`` (module docstring)."""

    def __init__(
        self,
        plant: GapPlant,
        params: ModelParams,
        runs: Sequence[MeasuredRun],
        signals: Sequence[str],
        substeps: int | None = None,
        start_readings: Sequence[str] | None = None,
    ) -> None:
        self.plant = plant
        self.model = plant.model
        self._given_params = params  # what __reduce__ rebuilds from (make_params' class is made at run time)
        self._start_readings = None if start_readings is None else tuple(start_readings)
        self.params = plant.make_params(params)
        switches = {
            name: True
            for name, reading in plant.reading_switches
            if runs and all(reading in run.readings for run in runs)
        }
        if switches:
            self.params = dataclasses.replace(self.params, **switches)
        self.base = self.params.to_array()
        self.field_names = self.params.field_names()
        self.field_index = {name: i for i, name in enumerate(self.field_names)}
        self.runs = list(runs)
        self.signals = list(signals)
        self.output_index = [self.model.output_names.index(s) for s in self.signals]
        self.substeps = substeps or plant.substeps
        self._solvers: dict[float, Solver] = {}
        self.inputs = [self._input_matrix(run) for run in self.runs]
        self.spans = [{s: signal_range(run.readings[s], s) for s in self.signals} for run in self.runs]
        self.reference_states: list[FloatArray | None] = [None] * len(self.runs)
        # the states each run's first samples measure (``start_readings``: the readings that may be
        # used, None: every one logged)
        self.start_plans = [self._start_plan(run, start_readings) for run in self.runs]
        self._cache: OrderedDict[tuple[float, ...], list[FloatArray]] = OrderedDict()
        self.simulations = 0  # simulated frames, for the cost figures
        # each signal's residual is divided by its gap scale: a fit then reduces every signal's gap
        # in proportion, and a signal with a small gap is not sacrificed to one with a large gap
        self.gap_scale = {s: 1.0 for s in self.signals}

    def __reduce__(self) -> tuple[Any, ...]:
        """Pickled as what builds it again (on a Dask worker): the plant by its registered name,
        the given parameters, the runs, and the state the diagnosis set (reference trajectories,
        gap scales). The composed parameter class and the compiled solvers are made there anew;
        the simulation cache starts empty, as ``set_reference`` leaves it."""
        state = (list(self.reference_states), dict(self.gap_scale))
        return (
            _rebuilt,
            (
                self.plant.name,
                self._given_params,
                self.runs,
                self.signals,
                self.substeps,
                state,
                self._start_readings,
            ),
        )

    def _input_matrix(self, run: MeasuredRun) -> FloatArray:
        """The model's inputs at each sample of ``run``: each as logged, else fed from the run as
        the plant declares (``GapPlant.reference_inputs``: a reading, or the time since the first
        sample), else at its default."""
        references = dict(self.plant.reference_inputs)
        columns = []
        for name, default in zip(self.model.input_names, self.model.input_defaults, strict=True):
            source = references.get(name)
            if name in run.inputs:
                columns.append(run.inputs[name])
            elif source == RUN_TIME:
                columns.append(run.time_s - run.time_s[0])
            elif source is not None and source in run.readings:
                columns.append(run.readings[source])
            else:
                columns.append(np.full(run.n, default))
        matrix = np.ascontiguousarray(np.column_stack(columns), dtype=np.float64)
        if self.substeps_for(run.dt_s) > 1:
            # a slow log's interval is driven by the mean of the samples either side where an input
            # is smooth, and where it jumps from the time within it that the readings' response
            # gives (``data.interval_inputs``); at 1 kHz a sample is held as is
            scaled = [run.readings[s] / signal_range(run.readings[s], s) for s in self.signals]
            return interval_inputs(matrix, np.column_stack(scaled) if scaled else np.zeros((run.n, 0)))
        return matrix

    def _start_plan(self, run: MeasuredRun, allowed: Sequence[str] | None) -> _StartPlan:
        """What a run's first samples say of its first state (``GapPlant.start_readings``)."""
        solved: list[tuple[int, int, float]] = []
        used: list[str] = []
        names, outputs = self.model.state_names, self.model.output_names
        for state, reading in self.plant.start_readings:
            if state not in names or reading not in outputs or reading not in run.readings:
                continue
            if (allowed is not None and reading not in allowed) or reading in used:
                continue
            first = measured_at(run.readings[reading], 0)
            if not math.isfinite(first):
                continue
            solved.append((names.index(state), outputs.index(reading), first))
            used.append(reading)
        leaders = {names[i] for i, _, _ in solved}
        followers = [
            (names.index(state), names.index(leader), factor)
            for state, leader, factor in self.plant.start_followers
            if state in names and leader in leaders
        ]
        return _StartPlan(solved, followers, tuple(used))

    def _integrators(self, r: int) -> list[tuple[int, int, str]]:
        """(state, output, reading) of each state run r's first samples measure that no steady state
        settles (an integrator: the piston's position, the shaft's angle)."""
        plan = self.start_plans[r]
        free = self.model.steady_free
        return [
            (state, column, reading)
            for (state, column, _first), reading in zip(plan.solved, plan.readings, strict=True)
            if not free[state]
        ]

    def integrator_readings(self) -> list[str]:
        """The compared readings that measure an integrator (``_integrators``) in some run."""
        found: list[str] = []
        for r in range(len(self.runs)):
            for _state, _column, reading in self._integrators(r):
                if reading in self.signals and reading not in found:
                    found.append(reading)
        return found

    def start_pins(self, r: int, p: FloatArray, x: FloatArray, u0: FloatArray) -> dict[int, float]:
        """State index -> value at run r's first sample: the measured states, solved from ``x`` so
        that the model's readings at ``p`` equal the measured ones (two Newton steps: the readings
        are affine in their states, up to an offset or gain among the parameters), and the states
        that start level with them."""
        plan = self.start_plans[r]
        return self._solved_pins(plan, plan.solved, p, x, u0, shift_followers=False)

    def held_pins(
        self, r: int, p: FloatArray, x: FloatArray, u0: FloatArray, sample: int
    ) -> dict[int, float]:
        """As ``start_pins``, at ``sample`` and for the measured states a steady state holds (an
        integrator: the piston's position, the shaft's angle) only. A warm-up settles the others
        from any start; these keep whatever they start with, so a window started from the
        reference trajectory would carry the config model's drift (every speed error integrated
        since the run's start) into every candidate's comparison. A state that follows one of
        them (the position filter of the rig's PID) moves with it by as much, keeping its lag."""
        run = self.runs[r]
        wanted = []
        for state, column, reading in self._integrators(r):
            value = measured_at(run.readings[reading], sample)
            if math.isfinite(value):
                wanted.append((state, column, value))
        return self._solved_pins(self.start_plans[r], wanted, p, x, u0, shift_followers=True)

    def _solved_pins(
        self,
        plan: _StartPlan,
        solved: Sequence[tuple[int, int, float]],
        p: FloatArray,
        x: FloatArray,
        u0: FloatArray,
        shift_followers: bool,
    ) -> dict[int, float]:
        if not solved:
            return {}
        before = np.array(x, dtype=np.float64)
        outputs = compiled_for(self.model)[0].outputs
        states = np.array([i for i, _, _ in solved])
        columns = np.array([j for _, j, _ in solved])
        target = np.array([v for _, _, v in solved])
        scales = np.asarray(self.model.state_scales, dtype=np.float64)[states]
        x = np.array(x, dtype=np.float64)
        x[states] = np.where(np.isfinite(x[states]), x[states], 0.0)
        y = np.empty(self.model.n_outputs)

        def readings(state: FloatArray) -> FloatArray:
            outputs(state, u0, p, y)
            return y[columns].copy()

        for _ in range(2):
            base = readings(x)
            jac = forward_jacobian(readings, x, base, 1e-6 * scales, at=states.tolist())
            step = np.linalg.lstsq(jac, target - base, rcond=None)[0]
            if not np.all(np.isfinite(step)):
                break
            x[states] += step
        pins = {int(i): float(x[i]) for i in states}
        for state, leader, factor in plan.followers:
            if leader not in pins:
                continue
            if shift_followers and np.isfinite(before[leader]) and np.isfinite(before[state]):
                pins[state] = float(before[state]) + factor * (pins[leader] - float(before[leader]))
            else:
                pins[state] = factor * pins[leader]
        return pins

    def substeps_for(self, dt_s: float) -> int:
        """Sub-steps per sample of a run logged every ``dt_s``: the plant's count, and more where a
        slow log's sample is longer than the fits' step (``GapPlant.fit_step_s``) by more than a
        tenth (a logger's clock a little slow keeps a 1 kHz log as it is)."""
        return max(self.substeps, math.ceil(dt_s / self.plant.fit_step_s - 0.1))

    def _solver(self, dt_s: float) -> Solver:
        key = round(dt_s, 12)
        if key not in self._solvers:
            self._solvers[key] = Solver(
                self.model, self.params, dt_s, self.substeps_for(dt_s), refresh_jacobian=False
            )
        return self._solvers[key]

    # parameters -------------------------------------------------------------------------------

    def param_array(self, values: Mapping[str, float], base: FloatArray | None = None) -> FloatArray:
        """The flat parameter array with ``values`` (plant parameters only) set."""
        p = (self.base if base is None else base).copy()
        for name, value in values.items():
            if ":" in name:
                continue
            p[self.field_index[name]] = value
        return p

    def params_of(self, p: FloatArray) -> ModelParams:
        """A parameter dataclass from a flat array (bool fields from 0/1)."""
        current = dataclasses.asdict(self.params)
        changes = {}
        for name, value in zip(self.field_names, p, strict=True):
            changes[name] = bool(value > 0.5) if isinstance(current[name], bool) else float(value)
        return dataclasses.replace(self.params, **changes)

    def set_reference(self, values: Mapping[str, float]) -> list[dict[str, FloatArray]]:
        """Simulate every run at ``values``: the states fit windows start from; returns the runs'
        compared readings there (output effects applied)."""
        plant_values, output_values = split_output_values(values)
        p = self.param_array(plant_values)
        found = []
        for r in range(len(self.runs)):
            states, readings = self.simulate_run(r, p)
            self.reference_states[r] = states
            series = {s: readings[:, j] for s, j in zip(self.signals, self.output_index, strict=True)}
            found.append(apply_output_effects(series, output_values, self.runs[r].dt_s))
        self._cache.clear()
        return found

    # simulation -------------------------------------------------------------------------------

    def initial_state(self, r: int, p: FloatArray, sample: int = 0) -> FloatArray:
        """A run's state at a sample: at the first, the measured states held and the others at their
        equilibrium with them (module docstring); elsewhere the steady state at its inputs."""
        params = self.params_of(p)
        u0 = self.inputs[r][sample]
        run = self.runs[r]
        pins = None
        if sample == 0:
            pins = self.start_pins(r, p, self.model.initial_guess(params, u0), u0)
        x = steady_state(
            self.model, params, u0, frame_s=run.dt_s, substeps=self.substeps_for(run.dt_s), pinned=pins
        )
        if sample == 0:
            self.plant.balance_start(x, u0, p)
        return x

    def _settled(self, r: int, x0: FloatArray, u0: FloatArray, dt_s: float) -> FloatArray:
        """A run's first state at the solver's parameters: from the reference state, the states the
        first samples do not measure settled at the first inputs with the measured ones held
        (cheaper than a steady-state solve per call), the held ones (shaft angle, piston position)
        kept where the reference has them, as ``steady_state`` keeps them. Left free, a cylinder's
        piston would travel for the whole settling time under a first valve command that is not
        zero."""
        solver = self._solver(dt_s)
        pins = self.start_pins(r, solver.p, x0, u0)
        held = ~np.asarray(self.model.steady_free, dtype=bool)
        x = x0.copy()
        for index, value in pins.items():
            held[index] = True
            x[index] = value
        held_values = x[held].copy()
        preroll = max(1, round(self.plant.warmup_s / dt_s))
        for _ in range(preroll):
            if not solver.step(x, u0):
                return x0
            x[held] = held_values
        self.simulations += preroll
        self.plant.balance_start(x, u0, solver.p)
        return x

    def simulate_run(self, r: int, p: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(states, readings) of a whole run from its first state (``initial_state``); rows = samples.
        The integrators are set where the data has them every ``INTEGRATOR_HORIZON_S``
        (``held_pins``), as a fit window's are at its start (module docstring)."""
        run = self.runs[r]
        x = self.initial_state(r, p)
        solver = self._solver(run.dt_s)
        solver.p[:] = p
        # only where such a reading is compared: an integrator no reading charges (the shaft's angle)
        # runs free, as it does on the rig
        compared = any(reading in self.signals for _state, _column, reading in self._integrators(r))
        horizon = max(1, round(INTEGRATOR_HORIZON_S / run.dt_s)) if compared else run.n
        states, readings = self._pinned_run(
            r, solver, x, self.inputs[r], p, 0, range(horizon, run.n, horizon)
        )
        self.simulations += run.n
        return states, readings

    def run_readings(self, r: int, values: Mapping[str, float]) -> dict[str, FloatArray]:
        """The compared readings of a whole run at ``values`` (output effects applied)."""
        plant_values, output_values = split_output_values(values)
        _, readings = self.simulate_run(r, self.param_array(plant_values))
        series = {s: readings[:, j] for s, j in zip(self.signals, self.output_index, strict=True)}
        return apply_output_effects(series, output_values, self.runs[r].dt_s)

    def window_readings(
        self, windows: Sequence[Window], values: Mapping[str, float]
    ) -> list[dict[str, FloatArray]]:
        """For each window, the compared readings over start:stop (output effects applied)."""
        plant_values, output_values = split_output_values(values)
        p = self.param_array(plant_values)
        raw = self._window_raw(windows, p)
        found = []
        for window, readings in zip(windows, raw, strict=True):
            series = {s: readings[:, j] for s, j in zip(self.signals, self.output_index, strict=True)}
            seen = apply_output_effects(series, output_values, self.runs[window.run].dt_s)
            offset = window.start - window.warm
            found.append({s: v[offset:] for s, v in seen.items()})
        return found

    def _window_raw(self, windows: Sequence[Window], p: FloatArray) -> list[FloatArray]:
        # the start too: the integrators are set again there (``_warmed_readings``)
        key = (*tuple(p.tolist()), *(float(i) for w in windows for i in (w.warm, w.start, w.stop)))
        cached = self._cache.get(key)
        if cached is not None:
            self._cache.move_to_end(key)
            return cached
        raw = []
        for window in windows:
            run = self.runs[window.run]
            solver = self._solver(run.dt_s)
            solver.p[:] = p
            reference = self.reference_states[window.run]
            inputs = self.inputs[window.run][window.warm : window.stop]
            if reference is None:
                x0 = self.initial_state(window.run, p, window.warm)
            else:
                x0 = reference[window.warm].copy()
                if window.warm > 0:
                    # the integrators start where the data has them (``held_pins``)
                    for index, value in self.held_pins(window.run, p, x0, inputs[0], window.warm).items():
                        x0[index] = value
                self.plant.prepare_state(x0, p)
                if window.warm == 0:
                    x0 = self._settled(window.run, x0, inputs[0], run.dt_s)
            readings = self._warmed_readings(window, solver, x0, inputs, p)
            self.simulations += inputs.shape[0]
            raw.append(readings)  # rows: samples warm..stop-1
        self._cache[key] = raw
        if len(self._cache) > 64:
            self._cache.popitem(last=False)
        return raw

    def _warmed_readings(
        self, window: Window, solver: Solver, x0: FloatArray, inputs: FloatArray, p: FloatArray
    ) -> FloatArray:
        """A window's readings from ``x0`` at its warm-up start (nan from a divergence on). The
        integrators are set where the data has them again at the first compared sample
        (``held_pins``): over the warm-up they carry every speed error of the candidate, and a
        stick-slip model that breaks away once where the rig did not (or a few milliseconds
        apart) would start the window a slip's travel off, an offset its position reading then
        charges at every sample though the speed reading has already charged the slip."""
        # a window from the run's first sample starts at the measured states already (``_settled``)
        lead = window.start - window.warm if window.warm > 0 else 0
        pins_at = [lead] if self._integrators(window.run) and 0 < lead < inputs.shape[0] else []
        return self._pinned_run(window.run, solver, x0, inputs, p, window.warm, pins_at)[1]

    def _pinned_run(
        self,
        r: int,
        solver: Solver,
        x0: FloatArray,
        inputs: FloatArray,
        p: FloatArray,
        first_sample: int,
        pins_at: Sequence[int],
    ) -> tuple[FloatArray, FloatArray]:
        """(states, readings) over ``inputs`` of run r from ``x0`` (rows: samples from
        ``first_sample`` on), the integrators set where the data has them (``held_pins``) at each
        row of ``pins_at``; nan from a divergence on (a diverged candidate's error is infinite)."""
        n = inputs.shape[0]
        states = np.full((n, self.model.n_states), np.nan)
        readings = np.full((n, self.model.n_outputs), np.nan)
        bounds = [0, *pins_at, n]
        x = x0
        for start, stop in itertools.pairwise(bounds):
            if start > 0:
                for index, value in self.held_pins(r, p, x, inputs[start], first_sample + start).items():
                    x[index] = value
            chunk_states, chunk_readings, done = solver.run(x, inputs[start:stop])
            length = stop - start
            kept = min(done, length)
            states[start : start + kept] = chunk_states[:kept]
            readings[start : start + kept] = chunk_readings[:kept]
            if done < length:
                break
            x = chunk_states[length].copy()
        return states, readings

    # residuals --------------------------------------------------------------------------------

    def window_weights(self, windows: Sequence[Window]) -> dict[str, float]:
        """1 / (g * span * sqrt(N)) per signal: squared residuals sum to the sum of (NRMSE / g)^2,
        g the signal's gap scale (1 unless set: then the cost is relative to the nominal gap)."""
        total = sum(w.n for w in windows)
        weights = {}
        for s in self.signals:
            span = float(np.mean([self.spans[w.run][s] for w in windows]))
            weights[s] = 1.0 / (self.gap_scale[s] * span * math.sqrt(max(total, 1)))
        return weights

    def residual_vector(
        self, windows: Sequence[Window], values: Mapping[str, float], weights: Mapping[str, float]
    ) -> FloatArray:
        """Weighted measured - model over the windows, signals stacked; non-finite -> large."""
        model = self.window_readings(windows, values)
        parts = []
        for window, readings in zip(windows, model, strict=True):
            run = self.runs[window.run]
            for s in self.signals:
                parts.append((run.readings[s][window.start : window.stop] - readings[s]) * weights[s])
        vector = np.concatenate(parts)
        bad = ~np.isfinite(vector)
        if np.any(bad):
            vector[bad] = 10.0  # a diverged simulation: far worse than any real candidate
        return vector


def _rebuilt(
    plant_name: str,
    params: ModelParams,
    runs: Sequence[MeasuredRun],
    signals: Sequence[str],
    substeps: int,
    state: tuple[list[FloatArray | None], dict[str, float]],
    start_readings: Sequence[str] | None = None,
) -> Evaluator:
    """An ``Evaluator`` unpickled (``Evaluator.__reduce__``)."""
    from hil_plant.gap.plants import gap_plant

    evaluator = Evaluator(gap_plant(plant_name), params, runs, signals, substeps, start_readings)
    evaluator.reference_states, evaluator.gap_scale = list(state[0]), dict(state[1])
    return evaluator
