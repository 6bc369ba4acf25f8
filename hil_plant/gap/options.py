"""The knobs of the gap diagnosis (``Options``); the defaults are what ``hil-plant diagnose`` uses."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Options:
    """Knobs of the diagnosis; the defaults are what ``hil-plant diagnose`` uses."""

    held_out_fraction: float = 0.4
    fit_budget_s: float | None = None  # seconds of fit windows (None: the plant's)
    screen_budget_s: float | None = None
    window_s: float = 2.0
    top_k: int = 3
    pair_from: int = 3
    second_from: int = 2  # effects a second screen on the best single's residual pairs with it
    max_nfev: int = 12
    explained_share: float = 0.5  # of the excess held-out gap, for "explained"
    # NRMSE above the noise floor below which a signal has no gap: the model-form error that a
    # nominal model leaves after the re-fit against a rig within a few percent of it (other forms,
    # another integrator, parameters the re-fit does not reach), with a margin, so that a clean rig
    # is not called a gap
    no_gap_excess: float = 0.006
    # an explanation must close at least this much of the combined NRMSE (the root mean square over
    # the signals: a gap of no_gap_excess on one of five signals is 0.0027 of it)
    min_closed_excess: float = 0.0025
    pair_margin_pct: float = 10.0  # a pair must close this many more points than its best single
    signals: tuple[str, ...] | None = None  # compare only these readings (None: all present)
    exclude_signals: tuple[str, ...] = ()  # withhold these readings (a channel the rig lacks)
    effects: tuple[str, ...] | None = None  # screen only these effects (None: the whole library)
    quiet: bool = False
    workers: int = 2  # processes for the independent fits (1 inside a benchmark worker)
    # the fits as tasks on the Dask cluster at this address instead of forked processes
    scheduler: str | None = None
