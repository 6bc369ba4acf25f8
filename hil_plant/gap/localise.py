"""Where the gap lives: per signal, per operating regime, in time and in frequency.

For the residual e = y_meas - y_model of each signal (after the nominal re-fit, so that drift of
known parameters is not counted):

- by regime: the share of the signal's squared residual that falls in each regime's samples, the
  regime's share of time, and their ratio (enrichment: 1 = the gap is spread evenly, 3 = it is three
  times denser there); the regimes overlap, so the same again over their exclusive partition
  (``partition``: each sample in one regime, shares that add up to 100 %);
- in time: the contiguous stretches of each regime, ranked by their share of the squared residual
  (the ``where`` list of the diagnosis);
- in frequency: the residual's power spectrum (Welch, 1 s segments), its strongest lines, its
  power by decade band, and its coherence with each input: a residual coherent with an input is a
  missing linear dynamic of that input; a line that no input explains (ripple, noise of a drive) is
  not.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.signal import coherence, find_peaks, welch

from hil_plant.gap.data import MeasuredRun
from hil_plant.gap.metrics import signal_range
from hil_plant.gap.regimes import REGIMES, BoolArray, exclusive_regimes, intervals
from hil_plant.gap.serialise import json_field
from hil_plant.models.base import FloatArray

BANDS_HZ: tuple[tuple[float, float], ...] = ((0.0, 1.0), (1.0, 10.0), (10.0, 100.0), (100.0, math.inf))


@dataclass
class RegimeShare:
    regime: str = field(metadata=json_field(omit=True))  # diagnosis.json keys the shares by regime
    time_fraction: float
    share_of_gap: float
    nrmse: float

    @property
    def enrichment(self) -> float:
        return self.share_of_gap / self.time_fraction if self.time_fraction > 0 else 0.0


@dataclass
class Spectrum:
    frequency_hz: FloatArray = field(metadata=json_field(omit=True))  # the report's figure only
    power: FloatArray = field(metadata=json_field(omit=True))
    peaks_hz: list[float]
    band_share: dict[str, float]
    # input -> residual-power-weighted coherence
    coherence: dict[str, float] = field(metadata=json_field(key="coherence_with_inputs"))


@dataclass
class SignalLocation:
    signal: str
    regimes: list[RegimeShare]
    spectrum: Spectrum | None
    stretches: list[dict[str, Any]] = field(default_factory=list)
    #: the regime shares over the exclusive partition (``hil_plant.gap.regimes.exclusive_regimes``)
    partition: list[RegimeShare] = field(default_factory=list)


def _band_name(low: float, high: float) -> str:
    return f"{low:g}-{high:g} Hz" if math.isfinite(high) else f">{low:g} Hz"


def residual_spectrum(residual: FloatArray, inputs: dict[str, FloatArray], dt_s: float) -> Spectrum | None:
    """Welch spectrum, lines, band shares and input coherence of one residual (module docstring)."""
    n = residual.size
    fs = 1.0 / dt_s
    segment = min(n, max(64, round(fs)))
    if n < 64:
        return None
    centred = residual - residual.mean()
    freq, power = welch(centred, fs=fs, nperseg=segment)
    total = float(np.sum(power)) or 1.0
    band_share = {}
    for low, high in BANDS_HZ:
        mask = (freq >= low) & (freq < high)
        band_share[_band_name(low, high)] = float(np.sum(power[mask]) / total)
    peaks, _ = find_peaks(power, prominence=0.05 * float(np.max(power)) if power.size else 0.0)
    ranked = sorted(peaks, key=lambda k: -power[k])[:3]
    coh: dict[str, float] = {}
    for name, values in inputs.items():
        if float(np.ptp(values)) <= 0.0:
            continue
        f_c, c_xy = coherence(values - values.mean(), centred, fs=fs, nperseg=segment)
        p_interp = np.interp(f_c, freq, power)
        weight = float(np.sum(p_interp)) or 1.0
        coh[name] = float(np.sum(c_xy * p_interp) / weight)
    return Spectrum(freq, power, [float(freq[k]) for k in ranked], band_share, coh)


def residuals(
    runs: Sequence[MeasuredRun], model: Sequence[dict[str, FloatArray]], signal: str
) -> list[FloatArray]:
    """Per run, the range-normalised residual of ``signal`` (non-finite model values count as 0)."""
    found = []
    for run, readings in zip(runs, model, strict=True):
        span = signal_range(run.readings[signal], signal)
        e = (run.readings[signal] - readings[signal]) / span
        found.append(np.where(np.isfinite(e), e, 0.0))
    return found


def regime_shares(
    per_run_residual: Sequence[FloatArray], regimes: Sequence[dict[str, BoolArray]]
) -> list[RegimeShare]:
    """Each regime's share of time and of the squared residual, and the NRMSE within it."""
    energy_total = sum(float(np.sum(e * e)) for e in per_run_residual) or 1.0
    n_total = sum(e.size for e in per_run_residual)
    shares = []
    for regime in REGIMES:
        energy = 0.0
        count = 0
        for e, tags in zip(per_run_residual, regimes, strict=True):
            mask = tags[regime]
            energy += float(np.sum(e[mask] ** 2))
            count += int(np.count_nonzero(mask))
        nrmse = math.sqrt(energy / count) if count else math.nan
        shares.append(RegimeShare(regime, count / n_total, energy / energy_total, nrmse))
    return shares


def localise(
    runs: Sequence[MeasuredRun],
    model: Sequence[dict[str, FloatArray]],
    regimes: Sequence[dict[str, BoolArray]],
    signals: Sequence[str],
    input_names: Sequence[str],
    max_stretches: int = 12,
) -> list[SignalLocation]:
    """Localise each signal's residual (module docstring) over all runs together."""
    found = []
    exclusive = [exclusive_regimes(tags) for tags in regimes]
    for signal in signals:
        per_run_residual = residuals(runs, model, signal)
        energy_total = sum(float(np.sum(e * e)) for e in per_run_residual) or 1.0
        shares = regime_shares(per_run_residual, regimes)
        stretches: list[dict[str, Any]] = []
        for r, (run, e, tags) in enumerate(zip(runs, per_run_residual, regimes, strict=True)):
            for regime in REGIMES:
                for a, b in intervals(tags[regime]):
                    if b - a < 3:
                        continue
                    share = float(np.sum(e[a:b] ** 2)) / energy_total
                    stretches.append(
                        {
                            "signal": signal,
                            "regime": regime,
                            "run": r,
                            "t_start_s": float(run.time_s[a]),
                            "t_end_s": float(run.time_s[b - 1]),
                            "share_of_gap": share,
                        }
                    )
        stretches.sort(key=lambda item: -float(item["share_of_gap"]))
        longest = max(range(len(runs)), key=lambda r: runs[r].n)
        spectrum = residual_spectrum(
            per_run_residual[longest],
            {name: runs[longest].inputs[name] for name in input_names if name in runs[longest].inputs},
            runs[longest].dt_s,
        )
        partition = regime_shares(per_run_residual, exclusive)
        found.append(SignalLocation(signal, shares, spectrum, stretches[:max_stretches], partition))
    return found


def where_it_lives(
    runs: Sequence[MeasuredRun],
    regimes: Sequence[dict[str, BoolArray]],
    locations: Sequence[SignalLocation],
    held_gap: Mapping[str, float],
    signals: Sequence[str],
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Where the gap lives, by signal and regime and by stretch, largest share of the whole first.

    The weight of a regime or stretch in the whole gap is its share of its signal's squared gap
    times that signal's share of the squared held-out gap (``held_gap``) over all signals: a large
    share of a tiny gap is not where the gap lives. Each item's keys are in the order
    diagnosis.json writes them."""
    all_energy = {s: held_gap[s] ** 2 for s in signals}
    total_energy = sum(all_energy.values()) or 1.0
    where: list[dict[str, Any]] = []
    for loc in locations:
        for share in loc.regimes:
            if share.time_fraction <= 0.0 or share.share_of_gap <= 0.0:
                continue
            first, last = _regime_extent(runs, regimes, share.regime)
            where.append(
                {
                    "signal": loc.signal,
                    "regime": share.regime,
                    "t_start_s": first[1],
                    "t_end_s": last[1],
                    "share_of_gap": share.share_of_gap,
                    "time_share": share.time_fraction,
                    "share_of_total": share.share_of_gap * all_energy[loc.signal] / total_energy,
                    "run": first[0],
                }
            )
    where.sort(key=lambda item: -float(item["share_of_total"]))
    stretches = [
        {
            "signal": item["signal"],
            "regime": item["regime"],
            "t_start_s": item["t_start_s"],
            "t_end_s": item["t_end_s"],
            "share_of_gap": item["share_of_gap"],
            "share_of_total": item["share_of_gap"] * all_energy[loc.signal] / total_energy,
            "run": item["run"],
        }
        for loc in locations
        for item in loc.stretches
    ]
    return where, sorted(stretches, key=lambda item: -item["share_of_total"])[:12]


def _regime_extent(
    runs: Sequence[MeasuredRun], regimes: Sequence[dict[str, BoolArray]], regime: str
) -> tuple[tuple[int, float], tuple[int, float]]:
    """((run, time) of the first sample, (run, time) of the last sample) in a regime."""
    first: tuple[int, float] | None = None
    last: tuple[int, float] = (0, 0.0)
    for r, (run, tags) in enumerate(zip(runs, regimes, strict=True)):
        marks = np.flatnonzero(tags[regime])
        if marks.size:
            if first is None:
                first = (r, float(run.time_s[marks[0]]))
            last = (r, float(run.time_s[marks[-1]]))
    return first or (0, 0.0), last


def time_shares(runs: Sequence[MeasuredRun], tags: Sequence[dict[str, BoolArray]]) -> dict[str, float]:
    """Each regime's share of all the samples of the runs."""
    n_total = sum(run.n for run in runs)
    return {regime: sum(int(np.count_nonzero(t[regime])) for t in tags) / n_total for regime in tags[0]}
