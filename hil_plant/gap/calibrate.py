"""Calibration of the nominal model on a reference run: how ``configs/mts_press_mr_damper.yaml``
was made from the 0 A run of the MR damper data.

Two stages, because the two readings see different parameters: the closed loop (gain, lag, command
gain, displacement offset) is fitted on the displacement alone, then the load (damping, stiffness,
preload) on the force with the loop held. Fitted together, the force's large non-viscous part would
pull the loop's lag to mimic hysteresis and spoil the displacement.
"""

from __future__ import annotations

from pathlib import Path

from hil_plant.gap.data import read_measured
from hil_plant.gap.effects import FitParam
from hil_plant.gap.evaluate import Evaluator, Window
from hil_plant.gap.fit import fit
from hil_plant.gap.plants import gap_plant
from hil_plant.rigs.mts_press.equations import PressParams

LOOP = ("loop_gain_1_s", "loop_lag_s", "position_offset_mm")
LOAD = ("damping_Ns_m", "stiffness_N_m", "preload_N")


def calibrate_press(run_path: str | Path, params: PressParams | None = None) -> dict[str, float]:
    """Fitted nominal parameters of the press on one run (module docstring)."""
    plant = gap_plant("mts_press")
    base = params or PressParams()
    run = read_measured(run_path, ("position_cmd_mm",), {}, ("position_cmd_mm",), ("position_mm", "force_N"))
    window = [Window(0, 0, run.n, 0)]
    nominal = {p.name: p for p in plant.nominal_params(base)}
    # calibration starts from the datasheet-free defaults: allow wide moves, unlike a drift re-fit
    wide = {
        "loop_gain_1_s": FitParam(
            "loop_gain_1_s", "1/s", base.loop_gain_1_s, 1.0, 500.0, log=True, magnitude=False
        ),
        "loop_lag_s": FitParam("loop_lag_s", "s", base.loop_lag_s, 1e-4, 0.1, log=True, magnitude=False),
        "stiffness_N_m": FitParam("stiffness_N_m", "N/m", base.stiffness_N_m, -1e6, 1e6, magnitude=False),
    }
    gain = FitParam("command_gain", "1", base.command_gain, 0.5, 2.0, log=True, magnitude=False)
    loop = fit(
        Evaluator(plant, base, [run], ["position_mm"]),
        window,
        [wide.get(n, nominal[n]) for n in LOOP] + [gain],
        max_nfev=100,
    )
    load = fit(
        Evaluator(plant, base, [run], ["force_N"]),
        window,
        [wide.get(n, nominal[n]) for n in LOAD],
        fixed=loop.values,
        max_nfev=100,
    )
    return {**loop.values, **load.values}
