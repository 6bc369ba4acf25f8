"""Dasgupta, Watton, Pan (2006), plant ``hst``: the steady-state laws (eqs. 3.11, 5.1) and the
transient studies of Figs. 7-15, each run on the shipped config.

Inputs chosen where the paper is silent (each also printed under its figure):

- Figs. 7-8 (Rpl steps): valve current 8 mA, the upper level of the paper's 3-8 mA current steps.
- Figs. 10, 11, 13 (parameter sweeps): a current step 0 -> 8 mA at Rpl = 5e9 N s/m^5 (the load of
  Fig. 9), the motor starting from rest.
- Fig. 11: the stiffness ratio Kpm/Kpp is varied through Kpm with Kpp at the paper's 1e14 N/m^5.
- Fig. 12: a current step from rest to the current whose steady state is 50 rad/s at Rpl = 5e9
  (found by a root solve on the steady state, so the operating point is the paper's, not a guess).
- Fig. 14: a current step from rest to the current that settles at 85 rad/s, solved separately with
  and without the 1 mA dead band so both responses end at the paper's operating speed.
- Fig. 15: a ramp 0 -> 8 mA over 1 s, then held (the paper's "combined ramp and step").
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from hil_plant.acceptance.metrics import StepMetrics, step_metrics
from hil_plant.reproduce.judge import fmt, fmt_list, fmt_ms, fmt_pct_list, in_range, near, trend_agreement
from hil_plant.reproduce.results import Agreement, FigureSpec, Panel, Row, StudyResult, Trace
from hil_plant.reproduce.runs import Plant, step_wave
from hil_plant.rigs.hst.equations import HstParams
from hil_plant.solver import SimulationResult

PAPER = "Dasgupta 2006"
FIG = "Dasgupta et al. (2006)"

# The paper's own numbers (the statements the rows check), not model parameters
PAPER_DM_M3_RAD = 1.68e-6
PAPER_RL_NMS_RAD = 0.01146
PAPER_TST_NM = 2.5
PAPER_PSUPL_PA = 100.0e5
PAPER_RLKG_NSM5 = 1.5e12
PAPER_CURRENT_RANGE_MA = (3.0, 8.0)
M3S_TO_LPM = 6.0e4

RPL_FIG9_NSM5 = 5.0e9
STEP_CURRENT_MA = 8.0
SPEED = "speed_rad_s"
PMI = "p_motor_in_bar"
CURRENT = "valve_current_mA"
RPL = "load_resistance_Nsm5"
# trends smaller than these are numerical noise on a flat response, not a trend
OVERSHOOT_DEAD_ZONE_PCT = 0.5
TIME_DEAD_ZONE_S = 0.5e-3
# states of the hydro-mechanical part (the spool's two states drive it but do not depend on it)
HYDROMECHANICAL_STATES = ("Pmi_Pa", "Pmo_Pa", "omega_rad_s", "Ppp_Pa")


@dataclass
class HstContext:
    """The hst plant and the operating points several studies share (solved once per run)."""

    plant: Plant
    _currents: dict[tuple[float, bool], float] = field(default_factory=dict)

    @property
    def params(self) -> HstParams:
        params = self.plant.params
        if not isinstance(params, HstParams):
            raise TypeError(f"the hst studies need HstParams, got {type(params).__name__}")
        return params

    def current_for_speed(self, speed_rad_s: float, dead_band: bool = False) -> float:
        """The constant valve current whose steady state at Rpl = 5e9 runs at ``speed_rad_s``."""
        key = (speed_rad_s, dead_band)
        if key not in self._currents:
            plant = self.plant.variant(dead_band_enabled=dead_band)
            self._currents[key] = plant.input_for_reading(
                CURRENT, "omega_rad_s", speed_rad_s, (0.5, 14.0), {RPL: RPL_FIG9_NSM5}
            )
        return self._currents[key]


def _metrics(result: SimulationResult, name: str, at_s: float) -> StepMetrics:
    return step_metrics(result.time_s, result.column(name), at_s)


def _trace(label: str, result: SimulationResult, name: str, linestyle: str = "-") -> Trace:
    return Trace(label, result.time_s, result.column(name), linestyle)


def _speed_pmi_panels(runs: list[tuple[str, SimulationResult]]) -> tuple[Panel, ...]:
    return (
        Panel("motor inlet pressure Pmi (bar)", tuple(_trace(lbl, r, PMI) for lbl, r in runs)),
        Panel("motor speed (rad/s)", tuple(_trace(lbl, r, SPEED) for lbl, r in runs)),
    )


def hydromechanical_damping(plant: Plant, inputs: dict[str, float]) -> float:
    """Smallest damping ratio of the linearised plant's modes, spool excluded (1.0: all real).

    The spool's equation does not depend on the pressures or the speed, so the Jacobian is block
    triangular and the eigenvalues of the hydro-mechanical block are the plant's own modes.
    """
    model = plant.model
    u = plant.input_vector(inputs)
    x = plant.steady_state(inputs)
    p = plant.params.to_array()
    index = [model.state_names.index(name) for name in HYDROMECHANICAL_STATES]
    jacobian = np.zeros((len(index), len(index)))
    for column, k in enumerate(index):
        h = 1e-6 * model.state_scales[k]
        up, down = x.copy(), x.copy()
        up[k] += h
        down[k] -= h
        slope = (model.evaluate_derivative(up, u, p) - model.evaluate_derivative(down, u, p)) / (2.0 * h)
        jacobian[:, column] = slope[index]
    eigenvalues = np.linalg.eigvals(jacobian)
    ratios = [-float(e.real) / abs(complex(e)) for e in eigenvalues if abs(complex(e)) > 0.0]
    return min(ratios) if ratios else math.nan


# ---------------------------------------------------------------------------------------------
# steady state: eqs. 3.11, 5.1 and the operating points


STEADY_POINTS: tuple[tuple[float, float], ...] = ((3.0, 5.0e9), (8.0, 5.0e9), (8.0, 6.0e10), (5.0, 2.0e11))


def steady_state_study(ctx: HstContext) -> StudyResult:
    plant = ctx.plant
    rows: list[Row] = []
    leak_model: list[float] = []
    leak_exact: list[float] = []
    for current_mA, rpl in STEADY_POINTS:
        y = plant.steady_readings({CURRENT: current_mA, RPL: rpl})
        dp_Pa = (y[PMI] - y["p_motor_out_bar"]) * 1e5
        speed = y[SPEED]
        eq51_Nm = PAPER_DM_M3_RAD * dp_Pa - PAPER_RL_NMS_RAD * speed - PAPER_TST_NM
        model_Nm = y["torque_load_Nm"]
        error = abs(model_Nm - eq51_Nm)
        # a few % of the torque, or 0.02 N m where the load torque itself is small
        agrees: Agreement = "yes" if error <= max(0.03 * abs(eq51_Nm), 0.02) else "no"
        rows.append(
            Row(
                f"dasgupta.eq5_1.torque_{fmt(current_mA, 2)}mA_Rpl{rpl:.0e}",
                PAPER,
                f"Steady torque law eq. 5.1, Tl = Dm dP - 0.01146 w - 2.5, at {fmt(current_mA, 2)} mA, "
                f"Rpl = {rpl:.1e} N s/m^5 (w = {fmt(speed)} rad/s)",
                f"{fmt(eq51_Nm)} N m (eq. 5.1 from the model's Pmi, Pmo, w)",
                f"{fmt(model_Nm)} N m (Tl = Dp (Ppp - Pbp))",
                agrees,
                "" if agrees == "yes" else f"differs by {fmt(error)} N m",
                {"eq51_Nm": eq51_Nm, "model_Nm": model_Nm, "speed_rad_s": speed},
            )
        )
        leak_model.append(y["flow_in_lpm"] - y["flow_out_lpm"])
        leak_exact.append((y[PMI] + y["p_motor_out_bar"]) * 1e5 / PAPER_RLKG_NSM5 * M3S_TO_LPM)
    paper_leak_lpm = PAPER_PSUPL_PA / PAPER_RLKG_NSM5 * M3S_TO_LPM
    worst = max(abs(v / paper_leak_lpm - 1.0) for v in leak_model)
    leak_agrees = near(max(leak_model, key=lambda v: abs(v - paper_leak_lpm)), paper_leak_lpm, 0.03, 0.15)
    points = ", ".join(f"{fmt(c, 2)} mA/{r:.0e}" for c, r in STEADY_POINTS)
    rows.append(
        Row(
            "dasgupta.eq3_11.external_leakage",
            PAPER,
            f"External leakage V1 - V2 = Psupl/Rlkg, constant (eq. 3.11 with Pmi + Pmo ~ Psupl, "
            f"eq. 3.12), at {points}",
            f"{fmt(paper_leak_lpm)} l/min",
            fmt_list(leak_model, "l/min"),
            leak_agrees,
            ""
            if leak_agrees == "yes"
            else (
                f"up to {100 * worst:.1f} % below Psupl/Rlkg: in the model Pmi + Pmo is only "
                f"{fmt(min(leak_exact) / paper_leak_lpm * 100, 3)} % of Psupl at light load, because the "
                "leakage is a sizeable share of the valve flow at small openings (V1 > V2 needs "
                "Psupl - Pmi > Pmo); the exact form (Pmi + Pmo)/Rlkg holds (next row)"
            ),
            {"worst_relative_error": worst, **{f"leak_lpm_{i}": v for i, v in enumerate(leak_model)}},
        )
    )
    exact_error = max(abs(a / b - 1.0) for a, b in zip(leak_model, leak_exact, strict=True))
    exact_agrees = near(1.0 + exact_error, 1.0, 0.01, 0.05)
    rows.append(
        Row(
            "dasgupta.eq3_11.external_leakage_exact",
            PAPER,
            f"External leakage V1 - V2 = (Pmi + Pmo)/Rlkg (eq. 3.11, exact form), at {points}",
            fmt_list(leak_exact, "l/min") + " (from the model's Pmi, Pmo)",
            fmt_list(leak_model, "l/min"),
            exact_agrees,
            "" if exact_agrees == "yes" else f"differs by up to {100 * exact_error:.2f} %",
            {"worst_relative_error": exact_error},
        )
    )
    low, high = PAPER_CURRENT_RANGE_MA
    level_speeds = [plant.steady_readings({CURRENT: c, RPL: RPL_FIG9_NSM5})[SPEED] for c in (low, high)]
    levels = f"{low:g} mA: {fmt(level_speeds[0])}, {high:g} mA: {fmt(level_speeds[1])} rad/s"
    for speed, figure in ((50.0, "Fig. 12"), (85.0, "Fig. 14")):
        current = ctx.current_for_speed(speed)
        agrees = in_range(current, low, high)
        rows.append(
            Row(
                f"dasgupta.operating_point_{speed:.0f}rad_s",
                PAPER,
                f"The {figure} operating speed of about {speed:.0f} rad/s lies within the paper's "
                f"{low:.0f}-{high:.0f} mA current steps at Rpl = {RPL_FIG9_NSM5:.0e} N s/m^5",
                f"{speed:.0f} rad/s within {low:.0f}-{high:.0f} mA",
                f"{fmt(current)} mA gives {speed:.0f} rad/s ({levels})",
                agrees,
                "" if agrees == "yes" else f"the model needs {fmt(current)} mA",
                {
                    "current_mA": current,
                    "speed_low_rad_s": level_speeds[0],
                    "speed_high_rad_s": level_speeds[1],
                },
            )
        )
    return StudyResult(None, tuple(rows))


# ---------------------------------------------------------------------------------------------
# Figs. 7 and 8: Rpl steps


def _rpl_step_study(ctx: HstContext, fig: int, rpl_from: float, rpl_to: float) -> StudyResult:
    at_s = 0.2
    result = ctx.plant.run(1.0, {CURRENT: STEP_CURRENT_MA, RPL: step_wave(rpl_from, rpl_to, at_s)})
    speed, pmi = _metrics(result, SPEED, at_s), _metrics(result, PMI, at_s)
    direction = "increase" if rpl_to > rpl_from else "decrease"
    label = f"Rpl {rpl_from:.1e} -> {rpl_to:.1e} N s/m^5"
    figure = FigureSpec(
        f"dasgupta_fig{fig:02d}_rpl_step_{direction}",
        f"{FIG} Fig. {fig}: step {direction} of the load resistance, {label}",
        _speed_pmi_panels([(f"model, {label}", result)]),
        f"Valve current {STEP_CURRENT_MA:g} mA (chosen: the paper's upper current level); "
        f"Rpl step at t = {at_s:g} s; J = {ctx.params.J_kgm2:g} kg m^2 (shipped config).",
    )
    rows = []
    for name, m in (("speed", speed), ("Pmi", pmi)):
        agrees = in_range(m.rise_time_s, 0.050, 0.100)
        rows.append(
            Row(
                f"dasgupta.fig{fig}.rise_time_{name.lower()}",
                PAPER,
                f"Fig. {fig}: rise time of {name} after the Rpl step {rpl_from:.1e} -> {rpl_to:.1e} "
                f"(10-90 %, at {STEP_CURRENT_MA:g} mA)",
                "50-100 ms",
                fmt_ms(m.rise_time_s),
                agrees,
                "" if agrees == "yes" else "outside the paper's 50-100 ms",
                {"rise_time_s": m.rise_time_s, "initial": m.initial, "final": m.final},
            )
        )
    agrees_os: Agreement = "yes" if pmi.overshoot_pct < 5.0 else "no"
    rows.append(
        Row(
            f"dasgupta.fig{fig}.pressure_overshoot",
            PAPER,
            f"Fig. {fig}: negligible pressure overshoot after the Rpl step",
            "negligible (< 5 %)",
            f"{pmi.overshoot_pct:.1f} % (Pmi {fmt(pmi.initial)} -> {fmt(pmi.final)} bar)",
            agrees_os,
            "" if agrees_os == "yes" else "the model's pressure overshoots",
            {"overshoot_pct": pmi.overshoot_pct, "speed_initial": speed.initial, "speed_final": speed.final},
        )
    )
    return StudyResult(figure, tuple(rows))


def fig7_study(ctx: HstContext) -> StudyResult:
    return _rpl_step_study(ctx, 7, 7.5e9, 6.0e10)


def fig8_study(ctx: HstContext) -> StudyResult:
    return _rpl_step_study(ctx, 8, 5.0e11, 8.0e10)


# ---------------------------------------------------------------------------------------------
# Fig. 9: square-wave current


def fig9_study(ctx: HstContext) -> StudyResult:
    low, high = PAPER_CURRENT_RANGE_MA
    square = {"kind": "square", "low": low, "high": high, "period_s": 1.0, "start_s": 0.25}
    result = ctx.plant.run(2.25, {CURRENT: square, RPL: RPL_FIG9_NSM5})
    figure = FigureSpec(
        "dasgupta_fig09_square_wave_current",
        f"{FIG} Fig. 9: square-wave valve current {low:g}-{high:g} mA at Rpl = {RPL_FIG9_NSM5:.0e} N s/m^5",
        (
            Panel("valve current (mA)", (_trace("", result, CURRENT),)),
            *_speed_pmi_panels([("model", result)]),
        ),
        "Period 1 s (chosen: long enough for each level to settle); an ideal square wave, without the "
        "current fluctuations of the paper's Fig. 6.",
    )
    return StudyResult(figure, ())


# ---------------------------------------------------------------------------------------------
# Figs. 10, 11, 13: parameter sweeps on a current step from rest


def _sweep(
    ctx: HstContext, variants: list[tuple[str, Plant]], at_s: float = 0.1, duration_s: float = 0.9
) -> list[tuple[str, SimulationResult]]:
    inputs = {CURRENT: step_wave(0.0, STEP_CURRENT_MA, at_s), RPL: RPL_FIG9_NSM5}
    return [(label, plant.run(duration_s, inputs)) for label, plant in variants]


SWEEP_CAPTION = (
    f"Input (chosen): valve current step 0 -> {STEP_CURRENT_MA:g} mA at t = 0.1 s, motor from rest, "
    f"Rpl = {RPL_FIG9_NSM5:.0e} N s/m^5."
)


def fig10_study(ctx: HstContext) -> StudyResult:
    ripl_values = (3.2e12, 1.0e12, 3.2e11, 1.0e11)
    runs = _sweep(ctx, [(f"Ripl = {r:.1e} N s/m^5", ctx.plant.variant(Ripl_Nsm5=r)) for r in ripl_values])
    metrics = [_metrics(r, SPEED, 0.1) for _, r in runs]
    finals = [m.final for m in metrics]
    overshoots = [m.overshoot_pct for m in metrics]
    figure = FigureSpec(
        "dasgupta_fig10_cross_port_leakage",
        f"{FIG} Fig. 10: effect of the cross-port leakage resistance Ripl on the motor speed",
        (Panel("motor speed (rad/s)", tuple(_trace(lbl, r, SPEED) for lbl, r in runs)),),
        SWEEP_CAPTION,
    )
    agrees = trend_agreement(finals, increasing=False, dead_zone=0.01)
    spread = max(overshoots) - min(overshoots)
    damping_agrees: Agreement = "yes" if spread < 2.0 else "no"
    ripl_text = fmt_list(ripl_values, "N s/m^5", 2)
    rows = (
        Row(
            "dasgupta.fig10.lower_ripl_lower_speed",
            PAPER,
            f"Fig. 10: performance deteriorates as Ripl decreases (Ripl = {ripl_text})",
            "speed falls as Ripl falls",
            "final speed " + fmt_list(finals, "rad/s"),
            agrees,
            "" if agrees == "yes" else "the speed does not fall steadily with Ripl",
            {f"speed_{i}": v for i, v in enumerate(finals)},
        ),
        Row(
            "dasgupta.fig10.leakage_little_effect_on_damping",
            PAPER,
            "Fig. 10: motor leakage has little effect on the damping at high speed",
            "little change of overshoot",
            "speed overshoot " + fmt_pct_list(overshoots),
            damping_agrees,
            "" if damping_agrees == "yes" else f"overshoot changes by {spread:.1f} points",
            {"overshoot_spread_pct": spread},
        ),
    )
    return StudyResult(figure, rows)


def fig11_study(ctx: HstContext) -> StudyResult:
    kpp = ctx.params.Kpp_Nm5
    ratios = (0.5, 1.0, 2.0, 4.0)
    runs = _sweep(ctx, [(f"Kpm/Kpp = {q:g}", ctx.plant.variant(Kpm_Nm5=q * kpp)) for q in ratios])
    speed = [_metrics(r, SPEED, 0.1) for _, r in runs]
    pmi = [_metrics(r, PMI, 0.1) for _, r in runs]
    # the same largest ratio reached through Kpp instead: does the pump plenum's stiffness matter?
    _, through_kpp = _sweep(ctx, [("", ctx.plant.variant(Kpp_Nm5=kpp / ratios[-1]))])[0]
    nominal = runs[ratios.index(1.0)][1]
    kpp_effect = float(np.max(np.abs(through_kpp.column(SPEED) - nominal.column(SPEED))))
    figure = FigureSpec(
        "dasgupta_fig11_bulk_stiffness_ratio",
        f"{FIG} Fig. 11: effect of the bulk stiffness ratio Kpm/Kpp on the motor speed and Pmi",
        _speed_pmi_panels(runs),
        SWEEP_CAPTION + f" The ratio is varied through Kpm; Kpp = {kpp:.0e} N/m^5.",
    )
    ratio_text = fmt_list(ratios, "", 2)
    speed_os = [m.overshoot_pct for m in speed]
    pmi_os = [m.overshoot_pct for m in pmi]
    os_speed = trend_agreement(speed_os, True, OVERSHOOT_DEAD_ZONE_PCT)
    os_pmi = trend_agreement(pmi_os, True, OVERSHOOT_DEAD_ZONE_PCT)
    os_agrees: Agreement = (
        "yes" if os_speed == os_pmi == "yes" else "partly" if "yes" in (os_speed, os_pmi) else "no"
    )
    settle = [m.settling_time_s for m in speed]
    # within the 2 % band's own resolution a settling time is flat, not a trend
    settle_agrees = trend_agreement(settle, True, 0.02 * max(settle))
    delay_speed = [m.delay_time_s for m in speed]
    delay_pmi = [m.delay_time_s for m in pmi]
    d_speed = trend_agreement(delay_speed, False, 0.05 * TIME_DEAD_ZONE_S)
    d_pmi = trend_agreement(delay_pmi, False, 0.05 * TIME_DEAD_ZONE_S)
    delay_agrees: Agreement = (
        "yes" if d_speed == d_pmi == "yes" else "partly" if "yes" in (d_speed, d_pmi) else "no"
    )
    peaks = [m.peak for m in pmi]
    supply_bar = ctx.params.Psupl_Pa / 1e5
    speed_flat = max(speed_os) < OVERSHOOT_DEAD_ZONE_PCT
    overshoot_note = (
        "the model's speed does not overshoot at any ratio (its response is overdamped); "
        if speed_flat
        else "the speed overshoot does not grow steadily with the ratio; "
    )
    if min(peaks) > 0.9 * supply_bar:
        overshoot_note += (
            f"Pmi peaks at {fmt(min(peaks), 4)}-{fmt(max(peaks), 4)} bar at every ratio, at the "
            f"{fmt(supply_bar)} bar supply: the start-up peak is the supply pressure accelerating the "
            "shaft, not a stiffness effect."
        )
        if max(peaks) > supply_bar:
            # a valve-fed volume cannot rise above its supply: check the frame against a finer one
            fine = dataclasses.replace(ctx.plant, frame_s=ctx.plant.frame_s / 4.0)
            _, fine_run = _sweep(ctx, [("", fine)])[0]
            fine_peak = float(np.max(fine_run.column(PMI)))
            overshoot_note += (
                f" Peaks above the supply are the {fmt(ctx.plant.frame_s * 1e3, 2)} ms frame's overshoot "
                f"while the valve opens: at a quarter of the frame the nominal run peaks at "
                f"{fmt(fine_peak, 4)} bar."
            )
    else:
        overshoot_note += "the Pmi overshoot does not grow steadily with the ratio."
    plenum_note = (
        f" Reaching Kpm/Kpp = {ratios[-1]:g} through Kpp instead changes the speed by at most "
        f"{fmt(kpp_effect, 2)} rad/s: the pump plenum (pole Kpp/Rpl = {kpp / RPL_FIG9_NSM5:.0e} 1/s) is "
        "quasi-static, so only Kpm matters in the model."
    )
    rows = (
        Row(
            "dasgupta.fig11.overshoot_grows_with_ratio",
            PAPER,
            f"Fig. 11: the maximum overshoot grows with Kpm/Kpp (ratios {ratio_text})",
            "overshoot increases",
            f"speed {fmt_pct_list(speed_os)}; Pmi {fmt_pct_list(pmi_os)}",
            os_agrees,
            "" if os_agrees == "yes" else overshoot_note + plenum_note,
            {"kpp_effect_rad_s": kpp_effect, **{f"pmi_os_{i}": v for i, v in enumerate(pmi_os)}},
        ),
        Row(
            "dasgupta.fig11.settling_grows_with_ratio",
            PAPER,
            f"Fig. 11: the settling time grows with Kpm/Kpp (speed, 2 % band; ratios {ratio_text})",
            "settling time increases",
            "speed settling " + " / ".join(fmt_ms(s) for s in settle),
            settle_agrees,
            ""
            if settle_agrees == "yes"
            else f"the settling time barely depends on Kpm in the model "
            f"({fmt_ms(min(settle))} to {fmt_ms(max(settle))})",
            {f"settling_s_{i}": v for i, v in enumerate(settle)},
        ),
        Row(
            "dasgupta.fig11.delay_shrinks_with_ratio",
            PAPER,
            f"Fig. 11: the delay time (50 %) shrinks as Kpm/Kpp grows (ratios {ratio_text})",
            "delay time decreases",
            f"speed {' / '.join(fmt_ms(d) for d in delay_speed)}; "
            f"Pmi {' / '.join(fmt_ms(d) for d in delay_pmi)}",
            delay_agrees,
            ""
            if delay_agrees == "yes"
            else "only "
            + ("Pmi's" if d_pmi == "yes" else "the speed's" if d_speed == "yes" else "neither")
            + " delay shrinks steadily",
            {f"delay_pmi_s_{i}": v for i, v in enumerate(delay_pmi)}
            | {f"delay_speed_s_{i}": v for i, v in enumerate(delay_speed)},
        ),
    )
    return StudyResult(figure, rows)


def fig13_study(ctx: HstContext) -> StudyResult:
    rpl_values = (5.0e9, 2.0e10, 6.0e10, 2.0e11)
    at_s = 0.1
    runs = [
        (
            f"Rpl = {r:.1e} N s/m^5",
            ctx.plant.run(0.9, {CURRENT: step_wave(0.0, STEP_CURRENT_MA, at_s), RPL: r}),
        )
        for r in rpl_values
    ]
    speed = [_metrics(r, SPEED, at_s) for _, r in runs]
    pmi = [_metrics(r, PMI, at_s) for _, r in runs]
    figure = FigureSpec(
        "dasgupta_fig13_load_resistance",
        f"{FIG} Fig. 13: effect of the load resistance Rpl on Pmi and the motor speed",
        _speed_pmi_panels(runs),
        f"Input (chosen): valve current step 0 -> {STEP_CURRENT_MA:g} mA at t = {at_s:g} s, motor from rest.",
    )
    rpl_text = fmt_list(rpl_values, "N s/m^5", 2)
    p_final = [m.final for m in pmi]
    w_final = [m.final for m in speed]
    pmi_os = [m.overshoot_pct for m in pmi]
    speed_os = [m.overshoot_pct for m in speed]
    p_agrees = trend_agreement(p_final, True, 0.01)
    w_agrees = trend_agreement(w_final, False, 0.01)
    os_pmi = trend_agreement(pmi_os, False, OVERSHOOT_DEAD_ZONE_PCT)
    speed_never_overshoots = max(speed_os) < OVERSHOOT_DEAD_ZONE_PCT
    os_speed = trend_agreement(speed_os, False, OVERSHOOT_DEAD_ZONE_PCT)
    os_agrees: Agreement
    if os_pmi == "yes" and os_speed == "yes":
        os_agrees, os_note = "yes", ""
    elif os_pmi == "yes" and speed_never_overshoots:
        os_agrees = "partly"
        os_note = (
            "the Pmi overshoot falls with Rpl as stated; the model's speed does not overshoot at any Rpl "
            "(its speed response is overdamped), so the speed half of the statement cannot be seen"
        )
    elif "yes" in (os_pmi, os_speed):
        os_agrees = "partly"
        os_note = "only the " + ("Pmi" if os_pmi == "yes" else "speed") + " overshoot falls steadily with Rpl"
    else:
        os_agrees, os_note = "no", "neither overshoot falls steadily with Rpl"
    rows = (
        Row(
            "dasgupta.fig13.higher_rpl_higher_pressure",
            PAPER,
            f"Fig. 13 / sec. 5.3.4: steady pressure rises with Rpl ({rpl_text})",
            "Pmi increases",
            "final Pmi " + fmt_list(p_final, "bar"),
            p_agrees,
            "" if p_agrees == "yes" else "Pmi does not rise steadily with Rpl",
            {f"pmi_{i}": v for i, v in enumerate(p_final)},
        ),
        Row(
            "dasgupta.fig13.higher_rpl_lower_speed",
            PAPER,
            f"Fig. 13 / sec. 5.3.4: steady speed falls with Rpl ({rpl_text})",
            "speed decreases",
            "final speed " + fmt_list(w_final, "rad/s"),
            w_agrees,
            "" if w_agrees == "yes" else "the speed does not fall steadily with Rpl",
            {f"speed_{i}": v for i, v in enumerate(w_final)},
        ),
        Row(
            "dasgupta.fig13.higher_rpl_less_overshoot",
            PAPER,
            "Fig. 13 / sec. 5.3.4: higher Rpl damps more, the overshoot of speed and pressure decreases",
            "overshoot decreases",
            f"Pmi {fmt_pct_list(pmi_os)}; speed {fmt_pct_list(speed_os)}",
            os_agrees,
            os_note,
            {f"pmi_os_{i}": v for i, v in enumerate(pmi_os)}
            | {f"speed_os_{i}": v for i, v in enumerate(speed_os)},
        ),
    )
    return StudyResult(figure, rows)


# ---------------------------------------------------------------------------------------------
# Fig. 12: inertia


def fig12_study(ctx: HstContext) -> StudyResult:
    current = ctx.current_for_speed(50.0)
    at_s = 0.1
    inputs = {CURRENT: step_wave(0.0, current, at_s), RPL: RPL_FIG9_NSM5}
    inertias = (0.001, 0.003)
    runs = [(f"J = {j:g} kg m^2", ctx.plant.variant(J_kgm2=j).run(0.6, inputs)) for j in inertias]
    speed = {j: _metrics(r, SPEED, at_s) for j, (_, r) in zip(inertias, runs, strict=True)}
    pmi = {j: _metrics(r, PMI, at_s) for j, (_, r) in zip(inertias, runs, strict=True)}
    zeta = {
        j: hydromechanical_damping(ctx.plant.variant(J_kgm2=j), {CURRENT: current, RPL: RPL_FIG9_NSM5})
        for j in inertias
    }
    figure = FigureSpec(
        "dasgupta_fig12_load_inertia",
        f"{FIG} Fig. 12: effect of the load inertia (0.001 vs 0.003 kg m^2) near 50 rad/s",
        _speed_pmi_panels(runs),
        f"Input: valve current step 0 -> {current:.3f} mA at t = {at_s:g} s (the current whose steady "
        f"state is 50 rad/s at Rpl = {RPL_FIG9_NSM5:.0e} N s/m^5), motor from rest.",
    )
    lo, hi = speed[0.001], speed[0.003]
    damping_note = (
        f"Linearised at 50 rad/s the model's least damped hydro-mechanical mode has damping ratio "
        f"{fmt(zeta[0.003], 2)} at J = 0.003 and {fmt(zeta[0.001], 2)} at J = 0.001 (1 = all modes real)"
        + (
            ": the valve's pressure-flow coefficient (kf = 1.04e-8 per mA) damps the motor's hydraulic "
            "mode to critical or beyond, and that damping grows with J (as sqrt(J) for a valve-"
            "controlled motor), so more inertia makes the speed response slower, not oscillatory."
            if zeta[0.003] >= zeta[0.001]
            else "."
        )
    )
    os_agrees = near(hi.overshoot_pct, 40.0, 0.25, 0.5) if hi.overshoot_pct > 0 else "no"
    smaller: Agreement = "yes" if lo.overshoot_pct < hi.overshoot_pct - OVERSHOOT_DEAD_ZONE_PCT else "no"
    delay: Agreement = "yes" if lo.delay_time_s > hi.delay_time_s + TIME_DEAD_ZONE_S else "no"
    p_os: Agreement = (
        "yes" if pmi[0.003].overshoot_pct > pmi[0.001].overshoot_pct + OVERSHOOT_DEAD_ZONE_PCT else "no"
    )
    settle: Agreement = "yes" if hi.settling_time_s > lo.settling_time_s + TIME_DEAD_ZONE_S else "no"
    values = {
        "current_mA": current,
        "speed_os_pct_J0.001": lo.overshoot_pct,
        "speed_os_pct_J0.003": hi.overshoot_pct,
        "delay_s_J0.001": lo.delay_time_s,
        "delay_s_J0.003": hi.delay_time_s,
        "pmi_os_pct_J0.001": pmi[0.001].overshoot_pct,
        "pmi_os_pct_J0.003": pmi[0.003].overshoot_pct,
        "settling_s_J0.001": lo.settling_time_s,
        "settling_s_J0.003": hi.settling_time_s,
        "zeta_J0.001": zeta[0.001],
        "zeta_J0.003": zeta[0.003],
    }
    step_text = f"step 0 -> {current:.2f} mA"
    rows = (
        Row(
            "dasgupta.fig12.speed_overshoot_J0.003",
            PAPER,
            f"Fig. 12 / sec. 5.3.3: speed overshoot at J = 0.003 kg m^2 over 50 rad/s ({step_text})",
            "about 40 %",
            f"{hi.overshoot_pct:.1f} %",
            os_agrees,
            "" if os_agrees == "yes" else damping_note,
            values,
        ),
        Row(
            "dasgupta.fig12.smaller_overshoot_J0.001",
            PAPER,
            "Fig. 12: a smaller speed overshoot at J = 0.001 than at 0.003 kg m^2",
            "smaller at 0.001",
            f"{lo.overshoot_pct:.1f} % at 0.001 vs {hi.overshoot_pct:.1f} % at 0.003",
            smaller,
            ""
            if smaller == "yes"
            else "the trend is reversed: the lighter shaft is the less damped one "
            "in the model (see the damping ratios in the 40 % row)",
            values,
        ),
        Row(
            "dasgupta.fig12.delay_longer_at_J0.001",
            PAPER,
            "Fig. 12b: the delay time (50 % of the final speed) increases when J decreases 0.003 -> 0.001",
            "td(0.001) > td(0.003)",
            f"{fmt_ms(lo.delay_time_s)} at 0.001 vs {fmt_ms(hi.delay_time_s)} at 0.003",
            delay,
            ""
            if delay == "yes"
            else "the model's lighter shaft accelerates sooner, as Newton's law "
            "would have it; the paper's statement runs the other way",
            values,
        ),
        Row(
            "dasgupta.fig12.pressure_overshoot_grows_with_J",
            PAPER,
            "Fig. 12a / concl. (c): the pressure overshoot grows with the inertia",
            "larger at 0.003",
            f"Pmi {pmi[0.001].overshoot_pct:.1f} % at 0.001 vs {pmi[0.003].overshoot_pct:.1f} % at 0.003",
            p_os,
            "" if p_os == "yes" else "the model's Pmi peak does not grow with J",
            values,
        ),
        Row(
            "dasgupta.fig12.settling_grows_with_J",
            PAPER,
            "Fig. 12 / sec. 5.3.3: the settling time grows with the inertia",
            "longer at 0.003",
            f"{fmt_ms(lo.settling_time_s)} at 0.001 vs {fmt_ms(hi.settling_time_s)} at 0.003",
            settle,
            "" if settle == "yes" else "the settling time does not grow with J",
            values,
        ),
    )
    return StudyResult(figure, rows)


# ---------------------------------------------------------------------------------------------
# Fig. 14: valve dead band


def fig14_study(ctx: HstContext) -> StudyResult:
    at_s = 0.1
    cases = []
    for enabled in (False, True):
        current = ctx.current_for_speed(85.0, dead_band=enabled)
        plant = ctx.plant.variant(dead_band_enabled=enabled)
        result = plant.run(0.8, {CURRENT: step_wave(0.0, current, at_s), RPL: RPL_FIG9_NSM5})
        db = ctx.params.dead_band_mA if enabled else 0.0
        cases.append((f"dead band {db:g} mA (step 0 -> {current:.2f} mA)", current, result))
    without, with_db = (_metrics(r, SPEED, at_s) for _, _, r in cases)
    # how long the spool takes to cross the dead band: all the delay a dead band can add here
    db_run = cases[1][2]
    opened = np.nonzero((db_run.time_s >= at_s) & (db_run.column("spool_pos_mA") >= ctx.params.dead_band_mA))[
        0
    ]
    crossing_s = float(db_run.time_s[opened[0]]) - at_s if opened.size else math.nan
    figure = FigureSpec(
        "dasgupta_fig14_valve_dead_band",
        f"{FIG} Fig. 14: effect of the valve dead band (0 vs 1 mA) on the motor speed near 85 rad/s",
        (Panel("motor speed (rad/s)", tuple(_trace(lbl, r, SPEED) for lbl, _, r in cases)),),
        f"Input: valve current step from 0 at t = {at_s:g} s to the current that settles at 85 rad/s "
        f"(solved with and without the dead band); Rpl = {RPL_FIG9_NSM5:.0e} N s/m^5, "
        f"J = {ctx.params.J_kgm2:g} kg m^2.",
    )
    definitions = {
        "start": "start time ts (first departure beyond 2 % of the final speed)",
        "delay": "delay time td (50 % of the final speed)",
        "rise": "rise time tr (10-90 % of the final speed)",
    }
    paper_values = {"start": (0.010, 0.030), "delay": (0.040, 0.052), "rise": (0.060, 0.070)}
    measured = {
        "start": (without.start_time_s, with_db.start_time_s),
        "delay": (without.delay_time_s, with_db.delay_time_s),
        "rise": (without.rise_time_s, with_db.rise_time_s),
    }
    spool_lag_note = (
        f"The {ctx.params.spool_wn_rad_s / (2 * math.pi):.0f} Hz spool is past the "
        f"{fmt(ctx.params.dead_band_mA, 2)} mA dead band within {fmt_ms(crossing_s)} of the step (the "
        "first frame at or past it), so the dead band can add only that much; the paper's 20 ms longer "
        "start needs a much slower spool or a slowly rising current (its Fig. 6 current steps are not "
        "ideal)."
    )
    rows: list[Row] = []
    for key, text in definitions.items():
        (p0, p1), (m0, m1) = paper_values[key], measured[key]
        close = all(abs(m - p) <= 0.25 * p + 2e-3 for m, p in ((m0, p0), (m1, p1)))
        # the dead band's effect is reproduced when the model's increase is at least a quarter of
        # the paper's; a fraction of a millisecond is the direction only, not the effect
        rises = m1 - m0 >= 0.25 * (p1 - p0)
        agrees: Agreement = "yes" if close and rises else "partly" if close or rises else "no"
        values_text = "values near the paper's" if close else "values far from the paper's"
        change_text = (
            f"the dead band adds {fmt_ms(m1 - m0)} against the paper's {fmt_ms(p1 - p0)}"
            if m1 >= m0
            else f"the dead band shortens it by {fmt_ms(m0 - m1)}"
        )
        note = f"{values_text}; {change_text}."
        if key == "start":
            note += " " + spool_lag_note
        rows.append(
            Row(
                f"dasgupta.fig14.{key}_time",
                PAPER,
                f"Fig. 14 / sec. 5.3.5: {text}, dead band 0 -> 1 mA at ~85 rad/s (current steps from 0 "
                f"to {cases[0][1]:.2f} mA without and {cases[1][1]:.2f} mA with the dead band, each "
                "settling at 85 rad/s)",
                f"{p0 * 1e3:.0f} -> {p1 * 1e3:.0f} ms",
                f"{fmt_ms(m0)} -> {fmt_ms(m1)}",
                agrees,
                "" if agrees == "yes" else note,
                {"without_s": m0, "with_s": m1, "spool_crossing_s": crossing_s},
            )
        )
    os_rises = with_db.overshoot_pct > without.overshoot_pct + OVERSHOOT_DEAD_ZONE_PCT
    rows.append(
        Row(
            "dasgupta.fig14.dead_band_overshoot",
            PAPER,
            "Fig. 14 / concl. (e): the dead band increases the maximum overshoot",
            "overshoot increases",
            f"{without.overshoot_pct:.1f} % -> {with_db.overshoot_pct:.1f} %",
            "yes" if os_rises else "no",
            "" if os_rises else "the model's speed response has no overshoot with or without the dead band",
            {"without_pct": without.overshoot_pct, "with_pct": with_db.overshoot_pct},
        )
    )
    return StudyResult(figure, tuple(rows))


# ---------------------------------------------------------------------------------------------
# Fig. 15: ramp input


def _oscillation_about_trend(result: SimulationResult, start_s: float, end_s: float) -> float:
    """RMS of the speed about a quadratic fit over [start, end): what the ramp leaves unexplained."""
    t = result.time_s
    sel = (t >= start_s) & (t < end_s)
    speed = result.column(SPEED)[sel]
    fit = np.polynomial.Polynomial.fit(t[sel], speed, 2)
    return float(np.sqrt(np.mean((speed - fit(t[sel])) ** 2)))


def fig15_study(ctx: HstContext) -> StudyResult:
    ramp = {"kind": "ramp", "initial": 0.0, "final": STEP_CURRENT_MA, "start_s": 0.2, "end_s": 1.2}
    result = ctx.plant.run(2.0, {CURRENT: ramp, RPL: RPL_FIG9_NSM5})
    windows = ((0.3, 0.55), (0.95, 1.2))
    early, late = (_oscillation_about_trend(result, a, b) for a, b in windows)
    hold = _metrics(result, SPEED, 1.2)
    figure = FigureSpec(
        "dasgupta_fig15_ramp_input",
        f"{FIG} Fig. 15: speed response to a ramp current input",
        (
            Panel("valve current (mA)", (_trace("", result, CURRENT),)),
            Panel("motor speed (rad/s)", (_trace("model", result, SPEED),)),
        ),
        f"Input (chosen): valve current ramp 0 -> {STEP_CURRENT_MA:g} mA over 0.2-1.2 s, then held; "
        f"Rpl = {RPL_FIG9_NSM5:.0e} N s/m^5.",
    )
    ramp_zeta = min(
        hydromechanical_damping(ctx.plant, {CURRENT: c, RPL: RPL_FIG9_NSM5}) for c in (2.0, 5.0, 8.0)
    )
    # 0.1 rad/s: far above the solver's noise, far below what a plot would call oscillatory
    grows = late > early and late > 0.1
    os_seen = hold.overshoot_pct > 1.0
    agrees: Agreement = "yes" if grows else "partly" if os_seen else "no"
    row = Row(
        "dasgupta.fig15.ramp_more_oscillatory",
        PAPER,
        "Fig. 15 / concl. (f): with a ramp current the response becomes more oscillatory as the current "
        "(speed) increases",
        "oscillation grows along the ramp",
        f"speed RMS about its trend {fmt(early, 2)} rad/s (1-2.8 mA) vs {fmt(late, 2)} rad/s (6-8 mA); "
        f"{hold.overshoot_pct:.1f} % overshoot after the hold",
        agrees,
        ""
        if agrees == "yes"
        else "the model follows the ramp smoothly: linearised at 2, 5 and 8 mA its least damped "
        f"hydro-mechanical mode has damping ratio {fmt(ramp_zeta, 2)} (1 = every mode real, none oscillates)",
        {
            "early_rms_rad_s": early,
            "late_rms_rad_s": late,
            "hold_overshoot_pct": hold.overshoot_pct,
            "min_zeta": ramp_zeta,
        },
    )
    return StudyResult(figure, (row,))


STUDIES: tuple[tuple[str, Callable[[HstContext], StudyResult]], ...] = (
    ("steady-state laws (eqs. 3.11, 5.1) and operating points", steady_state_study),
    ("Fig. 7 Rpl step 7.5e9 -> 6e10", fig7_study),
    ("Fig. 8 Rpl step 5e11 -> 8e10", fig8_study),
    ("Fig. 9 square-wave current", fig9_study),
    ("Fig. 10 cross-port leakage Ripl", fig10_study),
    ("Fig. 11 bulk stiffness ratio Kpm/Kpp", fig11_study),
    ("Fig. 12 load inertia", fig12_study),
    ("Fig. 13 load resistance Rpl", fig13_study),
    ("Fig. 14 valve dead band", fig14_study),
    ("Fig. 15 ramp current", fig15_study),
)


def make_context(plant: Plant) -> HstContext:
    """The studies' shared context (hil_plant.reproduce.papers makes one per run)."""
    return HstContext(plant)
