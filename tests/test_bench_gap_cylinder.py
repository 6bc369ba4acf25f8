"""The cylinder truth simulator of the blind benchmark (hil_plant.bench.gap_truth_cylinder): written
apart from the library's cylinder, it must still be the same rig where no effect is hidden, and each
hidden effect it makes must show in the logs."""

from __future__ import annotations

import numpy as np
import pytest

from hil_plant.bench.gap_cases_cylinder import CYLINDER_STRONG, cylinder_case_runs
from hil_plant.bench.gap_truth import TABLE_STEP_S
from hil_plant.bench.gap_truth_cylinder import (
    TRANSDUCERS,
    CylinderTruthParams,
    cylinder_excitation,
    cylinder_readings,
    simulate_cylinder_truth,
)
from hil_plant.gap.metrics import nrmse
from hil_plant.rigs.cylinder.equations import CYLINDER, CylinderParams
from hil_plant.solver.simulate import Solver, steady_state

DT_S = 1.0e-3


def test_the_clean_truth_cylinder_is_the_library_cylinder_within_a_percent() -> None:
    truth = CylinderTruthParams()
    command, force = cylinder_excitation("load_steps", 3.0, np.random.default_rng(4))
    command = np.repeat(command[::10], 10)[: command.size]
    force = np.repeat(force[::10], 10)[: force.size]
    states = simulate_cylinder_truth(truth, command, force, 3.0, start="settled", position_m=0.1)
    physical = {k: v[::10] for k, v in cylinder_readings(states).items()}
    n = physical["position_mm"].size - 1
    u = np.zeros((n, CYLINDER.n_inputs))
    u[:, 0] = command[:: round(DT_S / TABLE_STEP_S)][:n]
    u[:, 1] = truth.mass
    u[:, 2] = force[:: round(DT_S / TABLE_STEP_S)][:n]
    u[:, 3] = 100.0
    params = CylinderParams(initial_position_m=float(states[0, 2]))
    x0 = steady_state(CYLINDER, params, np.array([0.0, truth.mass, force[0], 100.0]))
    _, readings, done = Solver(CYLINDER, params, DT_S, 3).run(x0, u)
    assert done == n
    for k, name in enumerate(CYLINDER.output_names):
        difference = physical[name][1 : n + 1] - readings[1 : n + 1, k]
        rms = float(np.sqrt(np.mean(difference**2)))
        # the same physics in other numerics (orifice regularisation, relief corner, friction sign):
        # within 1 % of the reading's range, or below its transducer's noise where the range is small
        # (the supply sits on its relief valve, a few tenths of a bar wide)
        allowed = max(0.01 * float(np.ptp(physical[name])), TRANSDUCERS[name][0])
        assert rms < allowed, (name, rms, allowed)
    assert np.ptp(physical["position_mm"]) > 20.0  # the piston moved: not a comparison of rests


@pytest.mark.parametrize("effect_id", sorted(CYLINDER_STRONG))
def test_every_hidden_cylinder_effect_changes_the_held_out_log(effect_id: str) -> None:
    hidden = ((effect_id, 1.0),)
    # short runs: 0.2 s to fit (unused), 2 s held out
    _, with_effect = cylinder_case_runs("c", hidden, seed=31, noisy=False, fit_s=0.2, held_s=2.0)
    _, without = cylinder_case_runs("c", hidden, seed=31, noisy=False, effects=False, fit_s=0.2, held_s=2.0)
    size = max(
        nrmse(with_effect.readings[s], without.readings[s], float(np.ptp(without.readings[s])) or 1.0)
        for s in without.readings
    )
    assert size > 0.01, size  # above the benchmark's detectability threshold at full strength


def test_a_drawn_case_is_the_same_from_its_seed() -> None:
    first = cylinder_case_runs("c", (("valve_dead_band", 0.5),), seed=8, fit_s=1.0, held_s=1.0)
    again = cylinder_case_runs("c", (("valve_dead_band", 0.5),), seed=8, fit_s=1.0, held_s=1.0)
    for a, b in zip(first, again, strict=True):
        for name in a.readings:
            np.testing.assert_array_equal(a.readings[name], b.readings[name])
    # another seed draws another rig, excitation and start
    other = cylinder_case_runs("c", (("valve_dead_band", 0.5),), seed=9, fit_s=1.0, held_s=1.0)
    assert not np.array_equal(first[0].inputs["valve_cmd_pct"], other[0].inputs["valve_cmd_pct"])


def test_a_step_run_draws_the_supply_below_its_relief_where_a_worn_pump_shows() -> None:
    # at the steps' 2-5 % the relief passes what the cylinder does not take, and a worn pump reads
    # as a lower relief setting; the fast moves ask more than the pump delivers
    command, force = cylinder_excitation("steps", 12.0, np.random.default_rng(5))
    assert 30.0 <= float(np.max(np.abs(command))) <= 60.0 + 5.0
    command = np.repeat(command[::10], 10)[: command.size]
    force = np.repeat(force[::10], 10)[: force.size]
    supply_bar = {}
    for wear in (0.0, 0.35):
        truth = CylinderTruthParams(pump_wear=wear)
        states = simulate_cylinder_truth(truth, command, force, 12.0, start="settled", position_m=0.1)
        readings = cylinder_readings(states)
        supply_bar[wear] = readings["p_supply_bar"]
    crack_bar = CylinderTruthParams().crack / 1e5
    assert float(np.min(supply_bar[0.0])) < 0.8 * crack_bar
    # the worn pump sags further and refills slower: more than a relief setting a bar lower would
    sag = supply_bar[0.0] - supply_bar[0.35]
    assert float(np.max(sag)) > 3.0 * float(np.median(sag))
