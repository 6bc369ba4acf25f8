"""Hancu, Maties, Balan (2005), plant ``cylinder``: the open-loop spool steps of Fig. 5 at three
load masses, the piston speeds the pump flow allows, and the built-in PID of Fig. 6.

Inputs chosen where the paper is silent (each also printed under its figure):

- Fig. 5: the rectangular spool signal is +100 % for 0.2 s, then -100 % for 0.2 s, then 0, from
  mid-stroke (100 mm): full opening, so the same run gives the pump-limited piston speeds, and short
  enough that the piston stays clear of the end stops.
- Fig. 6: a position setpoint step 100 -> 120 mm (10 % of the stroke) with the config's PID gains.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable

import numpy as np

from hil_plant.acceptance.metrics import step_metrics
from hil_plant.reproduce.judge import fmt, fmt_list, fmt_ms, fmt_pct, near
from hil_plant.reproduce.results import Agreement, FigureSpec, Panel, Row, StudyResult, Trace
from hil_plant.reproduce.runs import Plant, step_wave, window
from hil_plant.rigs.cylinder.equations import CylinderParams
from hil_plant.solver import SimulationResult

PAPER = "Hancu 2005"
FIG = "Hancu et al. (2005)"

# The paper's numbers (sec. 5): pump flow and piston areas, from which the speed limits follow
PAPER_QS_M3_S = 3.8 / 60000.0
PAPER_A1_M2 = 200.0e-6
PAPER_A2_M2 = 78.0e-6

COMMAND = "valve_cmd_pct"
MASS = "load_mass_kg"
SETPOINT = "position_setpoint_mm"
POSITION = "position_mm"
VELOCITY = "velocity_mm_s"

OPEN_S, REVERSE_S, CLOSE_S, END_S = 0.05, 0.25, 0.45, 0.7
SPOOL_PCT = 100.0
FIG5_MASSES_KG = (1.0, 10.0, 50.0)
FIG6_MASSES_KG = (1.0, 10.0, 20.0)
SETPOINT_FROM_MM, SETPOINT_TO_MM, SETPOINT_AT_S, PID_END_S = 100.0, 120.0, 0.1, 1.5
# speeds are read over the last 50 ms of each spool phase, where the piston runs at its limit
SPEED_WINDOW_S = 0.05
# the oscillation is read from 20 ms after the spool opens (past the first rush) to the reversal
OSCILLATION_FROM_S = 0.02
RESIDUAL_WINDOW_S = 0.3


def _params(plant: Plant) -> CylinderParams:
    if not isinstance(plant.params, CylinderParams):
        raise TypeError(f"the cylinder studies need CylinderParams, got {type(plant.params).__name__}")
    return plant.params


def _traces(runs: list[tuple[str, SimulationResult]], name: str) -> tuple[Trace, ...]:
    return tuple(Trace(label, r.time_s, r.column(name)) for label, r in runs)


def _rectangular_run(plant: Plant, mass_kg: float) -> SimulationResult:
    table = {
        "kind": "table",
        "interpolation": "hold",
        "points": [[0.0, 0.0], [OPEN_S, SPOOL_PCT], [REVERSE_S, -SPOOL_PCT], [CLOSE_S, 0.0]],
    }
    return plant.run(END_S, {COMMAND: table, MASS: mass_kg})


def _velocity_oscillation(result: SimulationResult) -> float:
    """RMS of the velocity about its end-of-phase value while the spool is fully open (mm/s)."""
    velocity = window(result, VELOCITY, OPEN_S + OSCILLATION_FROM_S, REVERSE_S)
    final = float(np.mean(window(result, VELOCITY, REVERSE_S - SPEED_WINDOW_S, REVERSE_S)))
    return float(np.sqrt(np.mean((velocity - final) ** 2)))


def fig5_study(plant: Plant) -> StudyResult:
    params = _params(plant)
    runs = [(f"M = {m:g} kg", _rectangular_run(plant, m)) for m in FIG5_MASSES_KG]
    oscillation = [_velocity_oscillation(r) for _, r in runs]
    overshoot = [
        step_metrics(
            r.time_s[r.time_s < REVERSE_S], r.column(VELOCITY)[r.time_s < REVERSE_S], OPEN_S, SPEED_WINDOW_S
        ).overshoot_pct
        for _, r in runs
    ]
    settle = [
        step_metrics(
            r.time_s[r.time_s < REVERSE_S], r.column(VELOCITY)[r.time_s < REVERSE_S], OPEN_S, SPEED_WINDOW_S
        ).settling_time_s
        for _, r in runs
    ]
    figure = FigureSpec(
        "hancu_fig05_rectangular_spool_signal",
        f"{FIG} Fig. 5: piston position and velocity for a rectangular spool signal, M = 1, 10, 50 kg",
        (
            Panel("spool command (%)", (Trace("", runs[0][1].time_s, runs[0][1].column(COMMAND)),)),
            Panel("piston position (mm)", _traces(runs, POSITION)),
            Panel("piston velocity (mm/s)", _traces(runs, VELOCITY)),
        ),
        f"Spool signal (chosen): +{SPOOL_PCT:g} % at {OPEN_S:g} s, -{SPOOL_PCT:g} % at {REVERSE_S:g} s, "
        f"0 at {CLOSE_S:g} s, from mid-stroke; no external force.",
    )
    increasing = all(b > 1.2 * a for a, b in itertools.pairwise(oscillation))
    agrees: Agreement = "yes" if increasing else "no"
    rows = [
        Row(
            "hancu.fig5.oscillation_grows_with_mass",
            PAPER,
            "Fig. 5: the load rising induces oscillations of the piston (oil elasticity), M = 1, 10, 50 kg",
            "oscillation grows with M",
            "velocity RMS about its final value "
            + fmt_list(oscillation, "mm/s")
            + f"; 2 % settling {' / '.join(fmt_ms(s) for s in settle)}"
            + f"; first-peak overshoot {' / '.join(fmt_pct(o) for o in overshoot)}",
            agrees,
            ("" if agrees == "yes" else "the velocity oscillation does not grow with the mass; ")
            + "the first velocity peak is the oil stored under pressure in the supply hose and the "
            "rod-side chamber, released as the spool opens; a light piston follows that surge, so the first "
            "peak shrinks as M grows while the oscillation that follows it grows",
            {f"oscillation_mm_s_{i}": v for i, v in enumerate(oscillation)}
            | {f"overshoot_pct_{i}": v for i, v in enumerate(overshoot)},
        )
    ]
    light = runs[0][1]
    extend = float(np.mean(window(light, VELOCITY, REVERSE_S - SPEED_WINDOW_S, REVERSE_S)))
    retract = -float(np.mean(window(light, VELOCITY, CLOSE_S - SPEED_WINDOW_S, CLOSE_S)))
    paper_extend = PAPER_QS_M3_S / PAPER_A1_M2 * 1e3
    paper_retract = PAPER_QS_M3_S / PAPER_A2_M2 * 1e3
    extend_agrees = near(extend, paper_extend, 0.03, 0.15)
    rows.append(
        Row(
            "hancu.max_speed_extend",
            PAPER,
            "Largest extending speed at full spool opening, pump-limited: QS/A1 (QS = 3.8 l/min, "
            "A1 = 200 mm^2), M = 1 kg",
            f"{fmt(paper_extend)} mm/s",
            f"{fmt(extend)} mm/s",
            extend_agrees,
            "" if extend_agrees == "yes" else "the extending speed is not pump-limited in the model",
            {"speed_mm_s": extend, "paper_mm_s": paper_extend},
        )
    )
    # Why retraction falls short: the rod side cannot exceed the relief pressure, so the bore side
    # (p1 = p2 A2/A1 at steady speed, friction aside) cannot push more than Kv sqrt(p1) through the
    # A->T land; the rest of the pump flow goes over the relief.
    kv = params.valve_rated_flow_m3_s / math.sqrt(params.valve_rated_dp_Pa)
    p_relief = params.relief_crack_Pa + params.relief_override_Pa
    bound = kv * math.sqrt(p_relief * params.A2_m2 / params.A1_m2) / params.A1_m2 * 1e3
    retract_agrees = near(retract, paper_retract, 0.03, 0.15)
    rows.append(
        Row(
            "hancu.max_speed_retract",
            PAPER,
            "Largest retracting speed at full spool opening, pump-limited: QS/A2 (A2 = 78 mm^2), M = 1 kg",
            f"{fmt(paper_retract)} mm/s",
            f"{fmt(retract)} mm/s",
            retract_agrees,
            ""
            if retract_agrees == "yes"
            else (
                "the model is valve-limited, not pump-limited, when retracting: at QS/A2 the bore side "
                f"would return A1 QS/A2 = {fmt(PAPER_QS_M3_S * PAPER_A1_M2 / PAPER_A2_M2 * 6e4)} l/min "
                "through the A->T land, which at the chosen valve rating "
                f"({fmt(params.valve_rated_flow_m3_s * 6e4)} l/min at {fmt(params.valve_rated_dp_Pa / 1e5)} "
                "bar per land) needs more bore pressure than the rod side can balance at the "
                f"{fmt(p_relief / 1e5)} bar relief (p1 <= p2 A2/A1). That caps the speed at "
                f"{fmt(bound)} mm/s before friction and the P->B drop (the model runs at {fmt(retract)}); "
                "the surplus pump flow goes over the relief. QS/A2 needs a larger valve or a higher relief "
                "setting"
            ),
            {"speed_mm_s": retract, "paper_mm_s": paper_retract, "valve_bound_mm_s": bound},
        )
    )
    return StudyResult(figure, tuple(rows))


def fig6_study(plant: Plant) -> StudyResult:
    params = _params(plant)
    closed_loop = plant.variant(pid_enabled=True)
    inputs = {SETPOINT: step_wave(SETPOINT_FROM_MM, SETPOINT_TO_MM, SETPOINT_AT_S)}
    runs = [(f"M = {m:g} kg", closed_loop.run(PID_END_S, {**inputs, MASS: m})) for m in FIG6_MASSES_KG]
    step_mm = SETPOINT_TO_MM - SETPOINT_FROM_MM
    metrics = [
        step_metrics(r.time_s, r.column(POSITION), SETPOINT_AT_S, final=SETPOINT_TO_MM) for _, r in runs
    ]
    residual = [float(np.ptp(window(r, POSITION, PID_END_S - RESIDUAL_WINDOW_S, PID_END_S))) for _, r in runs]
    setpoint = runs[0][1]
    figure = FigureSpec(
        "hancu_fig06_pid_step_response",
        f"{FIG} Fig. 6: step response with the built-in PID controller, M = 1, 10, 20 kg",
        (
            Panel(
                "piston position (mm)",
                (
                    Trace("setpoint", setpoint.time_s, setpoint.column(SETPOINT), "k--"),
                    *_traces(runs, POSITION),
                ),
            ),
            Panel("spool position (%)", _traces(runs, "spool_pos_pct")),
        ),
        f"Setpoint step (chosen) {SETPOINT_FROM_MM:g} -> {SETPOINT_TO_MM:g} mm at {SETPOINT_AT_S:g} s; "
        f"PID gains of the shipped config: Kp = {params.pid_kp_pct_per_mm:g} %/mm, "
        f"Ki = {params.pid_ki_pct_per_mm_s:g} %/(mm s), Kd = {params.pid_kd_pct_s_per_mm:g} % s/mm.",
    )
    light, heavy = metrics[0], metrics[-1]
    # worse means a larger overshoot, a longer (or never reached) settling, or a larger residual swing
    settles_later = (not math.isfinite(heavy.settling_time_s)) or (
        math.isfinite(light.settling_time_s) and heavy.settling_time_s > light.settling_time_s * 1.2
    )
    overshoots_more = heavy.overshoot_pct > light.overshoot_pct + 1.0
    swings_more = residual[-1] > max(2.0 * residual[0], 0.01 * step_mm)
    worse = [
        name
        for name, flag in (
            ("overshoot", overshoots_more),
            ("settling", settles_later),
            ("residual oscillation", swings_more),
        )
        if flag
    ]
    agrees: Agreement = "yes" if worse else "no"
    row = Row(
        "hancu.fig6.pid_degrades_with_mass",
        PAPER,
        f"Fig. 6: the same PID tuning degrades as the load rises 1 -> 20 kg (setpoint step "
        f"{SETPOINT_FROM_MM:g} -> {SETPOINT_TO_MM:g} mm)",
        "worse at 20 kg",
        f"overshoot {' / '.join(fmt_pct(m.overshoot_pct) for m in metrics)}; 2 % settling "
        f"{' / '.join(fmt_ms(m.settling_time_s) for m in metrics)}; position swing over the last "
        f"{RESIDUAL_WINDOW_S:g} s {fmt_list(residual, 'mm')} (M = 1 / 10 / 20 kg)",
        agrees,
        "" if agrees == "yes" else "the response at 20 kg is no worse than at 1 kg",
        {f"overshoot_pct_{i}": m.overshoot_pct for i, m in enumerate(metrics)}
        | {f"settling_s_{i}": m.settling_time_s for i, m in enumerate(metrics)}
        | {f"residual_mm_{i}": v for i, v in enumerate(residual)}
        | {"worse_count": float(len(worse))},
    )
    return StudyResult(figure, (row,))


STUDIES: tuple[tuple[str, Callable[[Plant], StudyResult]], ...] = (
    ("Fig. 5 rectangular spool signal, M = 1/10/50 kg", fig5_study),
    ("Fig. 6 built-in PID step, M = 1/10/20 kg", fig6_study),
)


def make_context(plant: Plant) -> Plant:
    """The studies' context: the cylinder plant itself (hil_plant.reproduce.papers)."""
    return plant
