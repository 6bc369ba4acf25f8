"""The diagnosis's options for the tests that diagnose truth-simulator logs end to end: one candidate
fitted, no pairs, small budgets, in-process (what they ask is not which pair wins)."""

from __future__ import annotations

from hil_plant.gap.options import Options

QUICK = Options(
    quiet=True,
    fit_budget_s=4.0,
    screen_budget_s=2.0,
    top_k=1,
    pair_from=0,
    second_from=0,
    max_nfev=8,
    workers=1,
)
