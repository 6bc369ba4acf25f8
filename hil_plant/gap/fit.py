"""Non-linear least-squares fits of effect and nominal parameters on fit windows, with confidence.

The cost is the sum over signals of NRMSE^2 on the fit windows (``Evaluator.residual_vector``).
Parameters are moved in a normalised coordinate u, so that one finite-difference step means the
same for a dead band in mA and a leakage factor::

    log parameter:     v = v_ref exp(u)                (positive values spanning decades)
    linear parameter:  v = v_ref + s u,  s = typical magnitude (probe, tolerance or range / 100)

``scipy.optimize.least_squares`` (trust-region reflective, bounds in u) with a forward-difference
Jacobian: one simulation of the windows per parameter per iteration, which is why fits keep to a
few parameters and a few seconds of windows.

Confidence: the 95 % interval of each parameter from the Gauss-Newton covariance at the optimum,
``sigma^2 (J^T J)^-1``, with sigma^2 from the residual and the number of samples replaced by the
number of independent ones (the residual of a dynamic model is correlated in time: N_eff =
N / (1 + 2 sum of its autocorrelation)), so the interval is not over-confident by that factor.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.optimize

from hil_plant.gap.effects import FitParam
from hil_plant.gap.evaluate import Evaluator, Window
from hil_plant.models.base import FloatArray

# weight of the prior residual per unit of u, relative to the root of the start cost: a move of one
# typical magnitude costs 1e-4 of the start cost, so the data decides wherever it can
PRIOR_WEIGHT = 0.01


@dataclass
class FitResult:
    """The outcome of one fit."""

    values: dict[str, float]  # every fitted parameter at the optimum
    ci: dict[str, tuple[float, float]]  # 95 % interval of each fitted parameter
    cost: float  # sum over signals of NRMSE^2 on the fit windows
    start_cost: float
    nfev: int
    success: bool
    message: str = ""
    fixed: dict[str, float] = field(default_factory=dict)
    budget_spent: bool = False  # stopped on ``max_nfev``, not on a tolerance: it may go on descending

    @property
    def all_values(self) -> dict[str, float]:
        return {**self.fixed, **self.values}


def _scale(param: FitParam, reference: float) -> float:
    candidates = [abs(x) for x in param.probes] + [abs(reference), param.tolerance * 10.0]
    typical = max(candidates)
    return typical if typical > 0.0 else (param.high - param.low) / 100.0


@dataclass(frozen=True)
class _Coordinates:
    params: tuple[FitParam, ...]
    reference: FloatArray
    scale: FloatArray

    def to_values(self, u: FloatArray) -> dict[str, float]:
        values = {}
        for i, param in enumerate(self.params):
            if param.log:
                value = self.reference[i] * math.exp(float(u[i]))
            else:
                value = self.reference[i] + self.scale[i] * float(u[i])
            values[param.name] = min(max(value, param.low), param.high)
        return values

    def to_u(self, values: Mapping[str, float]) -> FloatArray:
        u = np.zeros(len(self.params))
        for i, param in enumerate(self.params):
            value = values[param.name]
            u[i] = (
                math.log(value / self.reference[i])
                if param.log
                else (value - self.reference[i]) / self.scale[i]
            )
        return u

    def to_u_prior(self) -> FloatArray:
        """u of each parameter's null value (nan where it has none in u, a log parameter at 0)."""
        u = np.full(len(self.params), np.nan)
        for i, param in enumerate(self.params):
            if param.log:
                if param.null > 0.0:
                    u[i] = math.log(param.null / self.reference[i])
            else:
                u[i] = (param.null - self.reference[i]) / self.scale[i]
        return u

    def bounds(self) -> tuple[FloatArray, FloatArray]:
        low = np.empty(len(self.params))
        high = np.empty(len(self.params))
        for i, param in enumerate(self.params):
            if param.log:
                low[i] = math.log(max(param.low, 1e-300) / self.reference[i])
                high[i] = math.log(param.high / self.reference[i])
            else:
                low[i] = (param.low - self.reference[i]) / self.scale[i]
                high[i] = (param.high - self.reference[i]) / self.scale[i]
        return low, high


def _coordinates(params: Sequence[FitParam], start: Mapping[str, float]) -> _Coordinates:
    reference = []
    scale = []
    for param in params:
        value = float(start.get(param.name, param.initial()))
        if param.log:
            value = max(value, param.low if param.low > 0.0 else 1e-300, 1e-300)
        reference.append(value)
        scale.append(_scale(param, value))
    return _Coordinates(tuple(params), np.array(reference), np.array(scale))


def effective_samples(residual: FloatArray, segments: int = 1) -> float:
    """Independent samples in a correlated residual (module docstring), at least ``segments``."""
    n = residual.size
    if n < 8:
        return float(max(n, 1))
    centred = residual - residual.mean()
    spectrum = np.fft.rfft(centred, 2 * n)
    acf = np.fft.irfft(spectrum * np.conj(spectrum))[:n]
    if acf[0] <= 0.0:
        return float(n)
    acf = acf / acf[0]
    # sum the autocorrelation up to its first zero crossing (Geyer's initial positive sequence)
    crossing = np.argmax(acf < 0.0) if np.any(acf < 0.0) else n
    tau = 1.0 + 2.0 * float(np.sum(acf[1:crossing]))
    return max(n / max(tau, 1.0), float(segments))


def fit(
    evaluator: Evaluator,
    windows: Sequence[Window],
    params: Sequence[FitParam],
    start: Mapping[str, float] | None = None,
    fixed: Mapping[str, float] | None = None,
    max_nfev: int = 40,
) -> FitResult:
    """Least-squares fit of ``params`` (others held at ``fixed`` or their base values)."""
    start = dict(start or {})
    fixed = dict(fixed or {})
    weights = evaluator.window_weights(windows)
    coords = _coordinates(params, start)

    # a weak prior towards the null values (nominal: the config's) settles directions the data
    # cannot see, e.g. a force transducer's gain against the damper's own viscous coefficient
    prior_at = coords.to_u_prior()
    prior_scale = [PRIOR_WEIGHT]

    def residual(u: FloatArray) -> FloatArray:
        data = evaluator.residual_vector(windows, {**fixed, **coords.to_values(u)}, weights)
        prior = prior_scale[0] * np.where(np.isfinite(prior_at), u - prior_at, 0.0)
        return np.concatenate([data, prior])

    u0 = np.zeros(len(params))
    low, high = coords.bounds()
    # start strictly inside the bounds: the trust-region reflective method scales a step by the
    # distance to the bounds, so a start on a bound (a delay at 0, a spring at its limit) gives a
    # vanishing step and an immediate stop
    margin = np.minimum(0.01 * (high - low), 0.05)
    u0 = np.clip(u0, low + margin, high - margin)
    r0 = residual(u0)[: -len(params)] if params else residual(u0)
    start_cost = float(r0 @ r0)
    # the prior is relative to the gap: a move of one typical magnitude costs 1e-4 of the start cost
    prior_scale[0] = PRIOR_WEIGHT * math.sqrt(max(start_cost, 1e-300))
    if not params:
        return FitResult({}, {}, start_cost, start_cost, 1, True, "nothing to fit", fixed)
    solution = scipy.optimize.least_squares(
        residual, u0, bounds=(low, high), diff_step=1e-3, max_nfev=max_nfev, x_scale=1.0, method="trf"
    )
    values = coords.to_values(solution.x)
    r = solution.fun[: -len(params)]
    cost = float(r @ r)
    # a fit whose data cost rose (the prior pulled it) stands at its start: run again from there,
    # it would take the same steps, so its budget is not what stopped it
    reverted = cost > start_cost
    if reverted:
        values = coords.to_values(u0)
        cost = start_cost
        r = r0
    jac = solution.jac[: -len(params)]
    ci = _confidence(coords, solution.x, jac, r, len(windows) * len(evaluator.signals))
    return FitResult(
        values,
        ci,
        cost,
        start_cost,
        int(solution.nfev),
        bool(solution.success),
        solution.message,
        fixed,
        budget_spent=int(solution.status) == 0 and not reverted,
    )


def _confidence(
    coords: _Coordinates, u: FloatArray, jac: FloatArray, r: FloatArray, segments: int
) -> dict[str, tuple[float, float]]:
    n = r.size
    p = u.size
    n_eff = effective_samples(r, segments)
    sigma2 = float(r @ r) / max(n - p, 1)
    # the iid Gauss-Newton covariance, inflated by the residual's correlation time N / N_eff
    try:
        cov = np.linalg.pinv(jac.T @ jac) * sigma2 * (n / max(n_eff, 1.0))
    except np.linalg.LinAlgError:
        cov = np.full((p, p), np.inf)
    ci = {}
    for i, param in enumerate(coords.params):
        half = 1.96 * math.sqrt(max(float(cov[i, i]), 0.0))
        lo_u, hi_u = u[i] - half, u[i] + half
        if param.log:
            lo = coords.reference[i] * math.exp(min(lo_u, 300.0))
            hi = coords.reference[i] * math.exp(min(hi_u, 300.0))
        else:
            lo = coords.reference[i] + coords.scale[i] * lo_u
            hi = coords.reference[i] + coords.scale[i] * hi_u
        ci[param.name] = (max(lo, param.low), min(hi, param.high))
    return ci
