"""The fixed-step solver: accuracy against a tight Radau reference, convergence order, stability over
the configured envelope, fixed cost (no allocation) per frame."""

from __future__ import annotations

import dataclasses
import math
import tracemalloc

import numpy as np
import pytest
from numba import njit

from hil_plant.config import load_config, resolve_config
from hil_plant.models.base import ModelParams, PlantModel
from hil_plant.rigs.cylinder.equations import CYLINDER, CylinderParams
from hil_plant.rigs.hst.equations import HST, HstParams
from hil_plant.solver import Solver, steady_state
from hil_plant.solver.reference import reference_solution

FRAME_S = 1.0e-3


def _hst_inputs(n: int, current_mA: float, rpl: float) -> np.ndarray:
    return np.tile([current_mA, rpl], (n, 1)).astype(float)


def _cyl_inputs(n: int, cmd: float, mass: float, force: float = 0.0, setpoint: float = 100.0) -> np.ndarray:
    return np.tile([cmd, mass, force, setpoint], (n, 1)).astype(float)


def _scenarios() -> list[tuple[str, PlantModel, ModelParams, np.ndarray]]:
    cases: list[tuple[str, PlantModel, ModelParams, np.ndarray]] = []
    u = _hst_inputs(800, 3.0, 5e9)
    u[200:, 0] = 8.0
    cases.append(("hst current step 3->8 mA", HST, HstParams(), u))
    u = _hst_inputs(600, 8.0, 7.5e9)
    u[100:, 1] = 6e10
    cases.append(("hst Rpl step 7.5e9->6e10", HST, HstParams(), u))
    u = _hst_inputs(600, 8.0, 5e11)
    u[100:, 1] = 8e10
    cases.append(("hst Rpl step 5e11->8e10", HST, HstParams(), u))
    u = _hst_inputs(600, 8.0, 1e9)
    u[100:, 1] = 1e12
    cases.append(("hst Rpl 1e9->1e12 at K=1e15", HST, HstParams(Kpm_Nm5=1e15, Kpp_Nm5=1e15), u))
    u = _hst_inputs(800, 0.0, 5e9)
    u[100:, 0] = 5.0
    cases.append(("hst start from rest, J=0.003", HST, HstParams(J_kgm2=0.003), u))
    u = _hst_inputs(600, 0.0, 5e9)
    u[100:, 0] = 8.0
    cases.append(("hst dead band 1 mA", HST, HstParams(dead_band_enabled=True), u))
    cases.append(("hst start from rest 0->8 mA", HST, HstParams(), u.copy()))
    u = _hst_inputs(800, 2.0, 5e9)
    u[:, 0] = np.clip(2.0 + np.arange(800) * 0.01, 2.0, 8.0)
    cases.append(("hst ramp 2->8 mA", HST, HstParams(), u))
    u = _hst_inputs(1500, 3.0, 5e9)
    u[250:750, 0] = 8.0
    u[1250:, 0] = 8.0
    cases.append(("hst square 3-8 mA, cavitating on the down-step", HST, HstParams(), u))
    u = _hst_inputs(400, 15.0, 1e9)
    cases.append(("hst full stroke, Rpl=1e9", HST, HstParams(), u))
    for mass in (1.0, 10.0, 50.0):
        u = _cyl_inputs(900, 0.0, mass)
        u[100:500, 0] = 30.0
        u[500:, 0] = -30.0
        cases.append(
            (f"cylinder +-30 % spool, {mass:g} kg, into the end stop", CYLINDER, CylinderParams(), u)
        )
    u = _cyl_inputs(600, 100.0, 10.0)
    cases.append(("cylinder full opening, 10 kg", CYLINDER, CylinderParams(initial_position_m=0.0), u))
    u = _cyl_inputs(600, 0.0, 20.0, setpoint=100.0)
    u[100:, 3] = 150.0
    cases.append(("cylinder built-in PID, 20 kg", CYLINDER, CylinderParams(pid_enabled=True), u))
    u = _cyl_inputs(500, 20.0, 10.0, force=0.0)
    u[200:, 2] = 500.0
    cases.append(("cylinder load force step", CYLINDER, CylinderParams(), u))
    return cases


SCENARIOS = _scenarios()


def _default_substeps(model: PlantModel) -> int:
    return load_config(resolve_config(model.name)).solver.substeps


def _relative_errors(reference: np.ndarray, candidate: np.ndarray) -> np.ndarray:
    """Max error of each output as a fraction of that output's range over the scenario."""
    span = np.ptp(reference, axis=0)
    floor = 1e-3 * np.max(np.abs(reference), axis=0) + 1e-9
    return np.max(np.abs(candidate - reference), axis=0) / np.maximum(span, floor)


@pytest.mark.parametrize(("name", "model", "params", "inputs"), SCENARIOS, ids=[s[0] for s in SCENARIOS])
def test_within_one_percent_of_radau(
    name: str, model: PlantModel, params: ModelParams, inputs: np.ndarray
) -> None:
    x0 = steady_state(model, params, inputs[0])
    _, reference = reference_solution(model, params, inputs, x0, FRAME_S, rtol=1e-9)
    solver = Solver(model, params, FRAME_S, _default_substeps(model))
    _, readings, done = solver.run(x0, inputs)
    assert done == len(inputs)
    errors = _relative_errors(reference, readings)
    worst = int(np.argmax(errors))
    assert errors[worst] <= 0.01, (
        f"{name}: {model.output_names[worst]} off by {100 * errors[worst]:.3f} % of range"
    )


def test_convergence_order_is_about_three() -> None:
    """Halving the sub-step shrinks the error by about 2^3 on a smooth transient."""
    params = HstParams()
    inputs = _hst_inputs(400, 3.0, 5e9)
    inputs[100:, 0] = 8.0
    x0 = steady_state(HST, params, inputs[0])
    states_ref, _ = reference_solution(HST, params, inputs, x0, FRAME_S, rtol=1e-11)
    scales = np.asarray(HST.state_scales)
    errors = []
    for substeps in (2, 4, 8):
        states, _, _ = Solver(HST, params, FRAME_S, substeps).run(x0, inputs)
        errors.append(
            float(np.max(np.abs(states - states_ref)[:, [0, 2, 3, 4, 6]] / scales[[0, 2, 3, 4, 6]]))
        )
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 2.3), f"observed orders {orders}"


ENVELOPE = [
    (HST, HstParams(Kpm_Nm5=kpm, Kpp_Nm5=kpp), [current, rpl])
    for kpm in (1e12, 1e15)
    for kpp in (1e12, 1e15)
    for rpl in (1e9, 1e12)
    for current in (0.0, 15.0, -15.0)
] + [
    (CYLINDER, CylinderParams(bulk_modulus_Pa=beta), [cmd, mass, 0.0, 100.0])
    for beta in (2e8, 1.5e9)
    for mass in (1.0, 50.0)
    for cmd in (0.0, 100.0, -100.0)
]


@pytest.mark.parametrize(("model", "params", "u"), ENVELOPE)
def test_stable_over_the_envelope(model: PlantModel, params: ModelParams, u: list[float]) -> None:
    """At the configured sub-steps the state stays finite and physical at every corner of the envelope."""
    inputs = np.tile(np.asarray(u, dtype=float), (1500, 1))
    # a command reversal halfway exercises the stiffest transient the corner allows
    inputs[750:, 0] = -inputs[750:, 0]
    x0 = model.initial_guess(params, inputs[0])
    _, readings, done = Solver(model, params, FRAME_S, _default_substeps(model)).run(x0, inputs)
    assert done == len(inputs)
    assert np.all(np.isfinite(readings))
    pressures = [i for i, n in enumerate(model.output_names) if n.startswith("p_")]
    assert readings[:, pressures].min() >= -1.0, "gauge pressure below -1 bar (absolute vacuum)"


def test_step_does_not_allocate() -> None:
    params = HstParams()
    solver = Solver(HST, params, FRAME_S, 2)
    x = steady_state(HST, params, np.array([3.0, 5e9]))
    u = np.array([8.0, 5e9])
    for _ in range(100):
        solver.step(x, u)
    tracemalloc.start()
    before = tracemalloc.take_snapshot()
    for _ in range(5000):
        solver.step(x, u)
    after = tracemalloc.take_snapshot()
    tracemalloc.stop()
    grown = sum(stat.size_diff for stat in after.compare_to(before, "filename") if stat.size_diff > 0)
    assert grown < 2048, f"{grown} bytes retained by 5000 frame steps"


def test_nonfinite_state_is_reported_not_raised() -> None:
    params = dataclasses.replace(HstParams())
    solver = Solver(HST, params, FRAME_S, 2)
    x = np.full(HST.n_states, np.nan)
    assert solver.step(x, np.array([3.0, 5e9])) is False


@dataclasses.dataclass(frozen=True)
class _DecayParams(ModelParams):
    rate_1_s: float = 0.0


@njit(cache=True)
def _decay_derivative(x: np.ndarray, u: np.ndarray, p: np.ndarray, dxdt: np.ndarray) -> None:
    dxdt[0] = p[0] * x[0]


@njit(cache=True)
def _decay_outputs(x: np.ndarray, u: np.ndarray, p: np.ndarray, y: np.ndarray) -> None:
    y[0] = x[0]


def test_a_singular_step_matrix_is_a_failed_try_not_an_exception() -> None:
    # dx/dt = a x with a = 1 / (gamma tau) makes W = 1 - gamma tau a exactly zero; numba raises
    # ZeroDivisionError on 1 / 0, which inside the loop must be a failed try: the frame is redone
    # in finer sub-steps (W no longer singular), or else counted as a non-finite state
    from hil_plant.solver.rosenbrock import FD_RELATIVE_STEP, GAMMA

    frame_s, scale = 1e-3, 10.0
    delta = FD_RELATIVE_STEP * scale
    nearest = 1.0 / (GAMMA * frame_s)
    ulp = float(np.nextafter(nearest, math.inf)) - nearest
    # the rate whose finite-difference W diagonal rounds to exactly zero (the solver's own sums)
    rates = [
        nearest + k * ulp
        for k in range(-2000, 2000)
        if (-GAMMA * frame_s / delta) * 1.0 * ((nearest + k * ulp) * delta - 0.0) + 1.0 == 0.0
    ]
    assert rates
    rate = rates[0]
    model = PlantModel(
        name="singular_decay",
        paper="none: a test plant",
        params_type=_DecayParams,
        state_names=("x",),
        state_scales=(scale,),
        input_names=("u",),
        input_defaults=(0.0,),
        input_limits=((-1.0, 1.0),),
        output_names=("x",),
        derivative=_decay_derivative,
        outputs=_decay_outputs,
        initial_guess=lambda params, u: np.zeros(1),
        steady_free=(True,),
    )
    solver = Solver(model, _DecayParams(rate_1_s=rate), frame_s, 1, refresh_jacobian=False)
    x = np.zeros(1)
    assert solver.step(x, np.zeros(1)) is True
    assert x[0] == 0.0  # the equilibrium, through the finer sub-steps
    assert solver.refined_frames == 1
