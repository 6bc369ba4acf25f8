"""Named distributions of a campaign's drawn variables, each an inverse CDF on (0, 1).

Monte Carlo draws ``u`` uniform and Latin hypercube draws ``u`` stratified; both map it through the
same ``ppf`` here, so a variable means the same thing under either design::

    uniform      low, high                 flat between the bounds
    loguniform   low, high (> 0)           flat in log: a factor x0.3 .. x3 is as likely below 1 as above
    normal       mean, std (> 0)           unbounded
    truncnormal  mean, std, low, high      a normal kept within the bounds (a tolerance with a spec limit)
    triangular   low, mode, high           the engineer's "most likely" with hard bounds
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from hil_plant.models.base import FloatArray
from hil_plant.yaml_io import Section

__all__ = ["DISTRIBUTIONS", "Distribution", "parse_distribution"]

#: distribution name -> its keys (all required)
DISTRIBUTIONS: dict[str, tuple[str, ...]] = {
    "uniform": ("low", "high"),
    "loguniform": ("low", "high"),
    "normal": ("mean", "std"),
    "truncnormal": ("mean", "std", "low", "high"),
    "triangular": ("low", "mode", "high"),
}


@dataclass(frozen=True)
class Distribution:
    """A distribution by name and its keys' values (``DISTRIBUTIONS``)."""

    name: str
    values: tuple[tuple[str, float], ...]

    def __getitem__(self, key: str) -> float:
        return dict(self.values)[key]

    def ppf(self, u: FloatArray) -> FloatArray:
        """The values at the quantiles ``u`` (each in (0, 1))."""
        return _PPF[self.name](self, np.asarray(u, dtype=np.float64))

    def describe(self) -> str:
        return f"{self.name}(" + ", ".join(f"{k}={v:g}" for k, v in self.values) + ")"


def _uniform(d: Distribution, u: FloatArray) -> FloatArray:
    return d["low"] + u * (d["high"] - d["low"])


def _loguniform(d: Distribution, u: FloatArray) -> FloatArray:
    low, high = math.log(d["low"]), math.log(d["high"])
    return np.exp(low + u * (high - low))


def _normal(d: Distribution, u: FloatArray) -> FloatArray:
    from scipy.stats import norm

    return np.asarray(norm.ppf(u, loc=d["mean"], scale=d["std"]), dtype=np.float64)


def _truncnormal(d: Distribution, u: FloatArray) -> FloatArray:
    from scipy.stats import truncnorm

    a = (d["low"] - d["mean"]) / d["std"]
    b = (d["high"] - d["mean"]) / d["std"]
    return np.asarray(truncnorm.ppf(u, a, b, loc=d["mean"], scale=d["std"]), dtype=np.float64)


def _triangular(d: Distribution, u: FloatArray) -> FloatArray:
    low, mode, high = d["low"], d["mode"], d["high"]
    split = (mode - low) / (high - low)
    rising = low + np.sqrt(u * (high - low) * (mode - low))
    falling = high - np.sqrt((1.0 - u) * (high - low) * (high - mode))
    return np.where(u < split, rising, falling)


_PPF: dict[str, Callable[[Distribution, FloatArray], FloatArray]] = {
    "uniform": _uniform,
    "loguniform": _loguniform,
    "normal": _normal,
    "truncnormal": _truncnormal,
    "triangular": _triangular,
}


def parse_distribution(section: Section, extra_keys: frozenset[str]) -> Distribution:
    """The distribution a variable's section names (``distribution: loguniform, low: .., high: ..``);
    ``extra_keys`` are the section's other keys (its targets), allowed beside it."""
    name = section.string("distribution", choices=tuple(DISTRIBUTIONS))
    keys = DISTRIBUTIONS[name]
    section.check_keys(frozenset({"distribution", *keys}) | extra_keys, required=frozenset(keys))
    values = {key: section.number(key) for key in keys}
    if "low" in values and "high" in values and not values["low"] < values["high"]:
        raise section.error("high", f"must be above low ({values['low']:g}), got {values['high']:g}")
    if name == "loguniform" and values["low"] <= 0.0:
        raise section.error("low", f"a log-uniform range must be above 0, got {values['low']:g}")
    if "std" in values and values["std"] <= 0.0:
        raise section.error("std", f"must be > 0, got {values['std']:g}")
    if name == "truncnormal" and not values["low"] <= values["mean"] <= values["high"]:
        raise section.error("mean", f"{values['mean']:g} is outside [low, high]")
    if name == "triangular" and not values["low"] <= values["mode"] <= values["high"]:
        raise section.error("mode", f"{values['mode']:g} is outside [low, high]")
    return Distribution(name, tuple((key, values[key]) for key in keys))
