"""A small diagnosis result built by hand, for the tests of the diagnosis report (no fit runs).

Its figures are those of the MTS press pushing the MR damper at 1 A (``hil-plant diagnose
configs/mts_press_mr_damper.yaml --measured data/mts_mr_damper/chirp_1A.csv.gz``): displacement
1.61 % NRMSE before, 1.88 % after the nominal re-fit (worse), 1.86 % with the load friction; force
28.92 % -> 19.94 % -> 6.68 %; noise floors 0.42 % and 1.60 %. The fit-window figures say why the
re-fit made the displacement worse: it traded a little of it for much of the force. Its regimes
overlap as the real tags do (their time shares add up to more than 100 %).
"""

from __future__ import annotations

import math

import numpy as np

from hil_plant.gap.localise import RegimeShare, SignalLocation
from hil_plant.gap.metrics import combined_gap, excess
from hil_plant.gap.rank import Entry, HeldOut
from hil_plant.gap.regimes import REGIMES
from hil_plant.gap.result import Diagnosis
from hil_plant.gap.screen import Candidate

SIGNALS = ("position_mm", "force_N")
GAP_BEFORE = {"position_mm": 0.0161, "force_N": 0.2892}
GAP_REFIT = {"position_mm": 0.0188, "force_N": 0.1994}
GAP_EFFECT = {"position_mm": 0.0186, "force_N": 0.0668}
FLOORS = {"position_mm": 0.0042, "force_N": 0.0160}
FIT_BEFORE = {"position_mm": 0.0150, "force_N": 0.2700}
FIT_REFIT = {"position_mm": 0.0171, "force_N": 0.1810}
# as tagged (overlapping: 106.9 %) and as the exclusive partition (100 %)
TAGGED = {"low_speed": 0.323, "reversal": 0.343, "transient": 0.003, "saturation": 0.0, "steady": 0.02,
          "dynamic": 0.38}  # fmt: skip
PARTITION = {"low_speed": 0.254, "reversal": 0.343, "transient": 0.003, "saturation": 0.0,
             "steady": 0.02, "dynamic": 0.38}  # fmt: skip


def _held_out(per_signal: dict[str, float]) -> HeldOut:
    by_regime = {s: {r: per_signal[s] for r in REGIMES if TAGGED[r] > 0} for s in SIGNALS}
    exc = combined_gap({s: excess(v, FLOORS[s]) for s, v in per_signal.items()})
    return HeldOut(per_signal, by_regime, combined_gap(per_signal), exc, np.zeros(4))


def _shares(times: dict[str, float]) -> list[RegimeShare]:
    total = sum(times.values())
    return [RegimeShare(r, times[r], times[r] / total, 0.01) for r in REGIMES]


def tiny_diagnosis() -> Diagnosis:
    """The diagnosis result of the module docstring."""
    t = np.arange(0.0, 2.0, 1e-3)
    signals = {}
    for k, s in enumerate(SIGNALS):
        measured = np.sin(2 * math.pi * (k + 1) * t)
        signals[s] = {
            "measured": measured,
            "nominal": 0.8 * measured,
            "refit": 0.9 * measured,
            "corrected": 0.98 * measured,
        }
    traces = {"time_s": t, "signals": signals, "best": "load_friction", "regimes": {}}
    refit = _held_out(dict(GAP_REFIT))
    best = Entry(
        effects=("load_friction",),
        params={"gap_load_yield_N": 1184.7},
        ci={"gap_load_yield_N": (216.8, 2153.0)},
        nominal={},
        held_out=_held_out(dict(GAP_EFFECT)),
        fit_cost=1.0,
        fit_start_cost=2.0,
    )
    best.shrink_pct = 100 * (refit.gap - best.held_out.gap) / refit.gap
    best.closed_excess_pct = 100 * (refit.excess - best.held_out.excess) / refit.excess
    best.qualifies = True
    locations = [SignalLocation(s, _shares(TAGGED), None, [], _shares(PARTITION)) for s in SIGNALS]
    return Diagnosis(
        plant="mts_press",
        config="configs/mts_press_mr_damper.yaml",
        runs=["chirp_1A.csv.gz"],
        signals=list(SIGNALS),
        held_out="the later 40 % of chirp_1A.csv.gz (t >= 35.460 s, not used in any fit)",
        gap_before=dict(GAP_BEFORE),
        gap_before_all=dict(GAP_BEFORE),
        nominal_refit={"damping_Ns_m": 24518.0},
        gap_nominal_refit=dict(GAP_REFIT),
        floors=dict(FLOORS),
        locations=locations,
        where=[],
        stretches=[],
        screen=[Candidate("load_friction", 0.166, 0.1, {})],
        ranking=[best],
        verdict="explained",
        indistinguishable=[],
        nominal_held_out=refit,
        timings={"fit": 1.0},
        traces=traces,
        regime_time=dict(TAGGED),
        not_applicable={},
        gap_fit_before=dict(FIT_BEFORE),
        gap_fit_refit=dict(FIT_REFIT),
        fit_windows_s=8.0,
        not_compared={},
        regime_time_exclusive=dict(PARTITION),
        nominal_config={"damping_Ns_m": 4551.41},
    )
