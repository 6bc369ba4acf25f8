"""The diagnosis report: ``report.md``, ``report.html`` (self-contained, plots embedded) and
``diagnosis.json`` in one folder.

The report leads with the answer: the verdict, and per signal how much of the held-out gap remains
above its noise floor; then one table per signal (config model, nominal re-fit, with the effect,
noise floor), with a line wherever the re-fit made a signal worse and why (it is fitted on the fit
windows and judged on held-out data: both sets of numbers are shown). Every gap is NRMSE and says
so; shares of time and of the squared gap are shares, and say that. Regime time shares are given
over the exclusive partition (they add up to 100 %) next to the overlapping tags.

Figures (PNG beside the reports, matplotlib's Agg backend so no display is needed):

- ``where.png``: the residual-by-regime picture: for each signal, the share of its squared gap in
  each regime of the exclusive partition against the regime's share of time (a bar above its time
  mark means the gap is concentrated there);
- ``traces.png``: held-out traces, measured vs the config's model vs the re-fitted nominal vs the
  model corrected by the best-ranked effect, over the stretch where the gap is largest;
- ``spectrum.png``: the residual's power spectrum per signal;
- ``ranking.png``: the held-out gap of every fitted candidate against the nominal re-fit.
"""

from __future__ import annotations

import base64
import html
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from hil_plant.gap.effects import describe
from hil_plant.gap.metrics import excess, signal_range
from hil_plant.gap.regimes import PARTITION_ORDER, REGIMES
from hil_plant.gap.result import Diagnosis
from hil_plant.gap.story import TOLERANCE, best_entry, story_lines, tell


def _pct(value: float | None) -> str:
    """A fraction as a percentage (a share, or an NRMSE in a column that says NRMSE)."""
    if value is None or not math.isfinite(value):
        return "-"
    return f"{100.0 * value:.2f} %"


def _nrmse(value: float | None) -> str:
    """An NRMSE where no column header names it: the unit goes with the number."""
    text = _pct(value)
    return text if text == "-" else f"{text} NRMSE"


def floor_lines(diagnosis: Diagnosis) -> list[str]:
    """The model-form floor in words: per signal and regime, the gap left above the model-form
    tolerance, and whether the explanation acts there (``Diagnosis.model_floor``)."""
    lines = []
    best = best_entry(diagnosis)
    named = best is not None and (best.qualifies or best.partly)
    for c in diagnosis.model_floor:
        made_worse = (
            math.isfinite(c["excess_baseline"]) and c["excess_left"] > c["excess_baseline"] + TOLERANCE
        )
        if made_worse and best is not None:
            where = f"{best.name} makes it worse here, and no library effect explains it"
        elif c["explanation_acts"]:
            where = f"{best.name if best is not None else 'the explanation'} acts here but leaves this"
        elif named and best is not None:
            where = f"{best.name} does not act here, and no other library effect explains it"
        else:
            where = "no library effect explains it"
        lines.append(
            f"{c['signal']} in {c['regime']} ({100 * c['time_share']:.1f} % of the held-out time): "
            f"{_nrmse(c['excess_left'])} above the noise floor (baseline {_nrmse(c['excess_baseline'])}), "
            f"{100 * c['share_of_remainder']:.0f} % of what is left: {where}"
        )
    return lines


def refit_lines(diagnosis: Diagnosis) -> list[str]:
    """The nominal re-fit: each parameter's move, kept or refused and why, and what the re-fit did
    to the held-out error (``hil_plant.gap.baseline``)."""
    held = diagnosis.refit_held_out
    lines = []
    if held:
        lines.append(
            "Held-out NRMSE with the config's values -> with every re-fitted value -> with the "
            "baseline (the values kept): "
            + "; ".join(
                f"{s} {_nrmse(held['config'][s])} -> {_nrmse(held['refit'][s])} -> "
                f"{_nrmse(held['baseline'][s])}"
                for s in diagnosis.signals
            )
            + "."
        )
        lines.append("")
    kept = {"all": "kept", "some": "kept in part", "none": "refused: the config's values stand"}
    lines.append(f"The re-fit is {kept.get(diagnosis.refit_kept, diagnosis.refit_kept)}.")
    lines.append("")
    lines += ["| parameter | config | re-fitted | moved | kept | why |", "|---|---|---|---|---|---|"]
    for m in diagnosis.refit_moves:
        lines.append(
            f"| `{m.name}` | {m.config:.6g} | {m.fitted:.6g} | {m.moved_pct:+.1f} % "
            f"| {'yes' if m.kept else 'no'} | {m.why} |"
        )
    return lines


def remaining_lines(diagnosis: Diagnosis) -> list[str]:
    """Per signal, what remains above the noise floor with the best entry (or after the re-fit)."""
    best = best_entry(diagnosis)
    lines = []
    for s in diagnosis.signals:
        gap = best.held_out.per_signal[s] if best is not None else diagnosis.gap_nominal_refit[s]
        floor = diagnosis.floors[s]
        above = excess(gap, floor)
        times = f", {gap / floor:.1f}x the floor" if floor > 0 and math.isfinite(gap) else ""
        lines.append(
            f"{s}: {_nrmse(gap)} against a noise floor of {_nrmse(floor)}: {_nrmse(above)} above it{times}"
        )
    return lines


def _largest_move(diagnosis: Diagnosis) -> str:
    """``, most of all damping_Ns_m (4551 -> 2.452e+04, x5.39)``: the re-fit's largest relative move
    (of the parameters that kept their sign), when it moved one by more than 10 %."""
    moves = {
        k: v / diagnosis.nominal_config[k]
        for k, v in diagnosis.nominal_refit.items()
        if diagnosis.nominal_config.get(k, 0.0) * v > 0.0
    }
    if not moves:
        return ""
    name = max(moves, key=lambda k: abs(math.log(moves[k])))
    if abs(math.log(moves[name])) < math.log(1.1):
        return ""
    config, refit = diagnosis.nominal_config[name], diagnosis.nominal_refit[name]
    return f", most of all {name} ({config:.4g} -> {refit:.4g}, x{moves[name]:.3g})"


def refit_worse_lines(diagnosis: Diagnosis) -> dict[str, str]:
    """Per signal the nominal re-fit made worse on the held-out data, a line saying why."""
    found: dict[str, str] = {}
    before, after = diagnosis.gap_fit_before, diagnosis.gap_fit_refit
    for s in diagnosis.signals:
        held_before, held_after = diagnosis.gap_before[s], diagnosis.gap_nominal_refit[s]
        if not held_after > held_before:
            continue
        text = (
            f"The nominal re-fit makes {s} worse on the held-out data ({_pct(held_before)} -> "
            f"{_pct(held_after)} NRMSE). It is fitted on {diagnosis.fit_windows_s:.1f} s of fit windows "
            f"(never on the held-out data) and judged on the held-out data. "
        )
        if s in before and s in after:
            fit_text = f"On the fit windows {s} went {_pct(before[s])} -> {_pct(after[s])} NRMSE"
            gains = [
                o for o in diagnosis.signals if o != s and o in before and o in after and after[o] < before[o]
            ]
            if after[s] > before[s] and gains:
                others = ", ".join(f"{o} {_pct(before[o])} -> {_pct(after[o])}" for o in gains)
                text += (
                    f"{fit_text}, while {others} NRMSE: the re-fit weighs all signals together and "
                    f"traded some of {s} for the larger gain there."
                )
            elif after[s] <= before[s]:
                text += (
                    f"{fit_text}: what the re-fit learnt there does not carry over to the held-out "
                    "data (another stretch of the run), a sign that its parameters took up part of "
                    f"a missing effect{_largest_move(diagnosis)}."
                )
            else:
                text += f"{fit_text}: the fit did not find a better point for it."
        floor = diagnosis.floors.get(s, math.nan)
        if diagnosis.refit_kept != "none" and held_after - held_before <= floor:
            text += (
                f" It is kept all the same: {s} grows by {_nrmse(held_after - held_before)}, within its "
                f"noise floor of {_nrmse(floor)} (a re-fitted value is refused only where it grows a "
                "signal's held-out error beyond its noise floor)."
            )
        found[s] = text
    return found


def _figures(diagnosis: Diagnosis, folder: Path) -> dict[str, Path]:
    """The report's figures (module docstring) written into ``folder``: name -> path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths: dict[str, Path] = {}
    for figure in (_where_figure, _traces_figure, _spectrum_figure, _ranking_figure):
        figure(diagnosis, folder, plt, paths)
    return paths


def _where_figure(diagnosis: Diagnosis, folder: Path, plt: Any, paths: dict[str, Path]) -> None:
    """where.png: each signal's share of its squared gap by regime against the regime's share of time."""
    signals = diagnosis.signals
    n = len(signals)

    fig, axes = plt.subplots(n, 1, figsize=(8, 1.8 + 1.6 * n), squeeze=False)
    for ax, loc in zip(axes[:, 0], diagnosis.locations, strict=True):
        regimes = loc.partition or loc.regimes
        shares = [r.share_of_gap for r in regimes]
        times = [r.time_fraction for r in regimes]
        x = np.arange(len(REGIMES))
        ax.bar(x, shares, color="tab:red", alpha=0.75, label="share of squared gap")
        ax.scatter(x, times, color="black", marker="_", s=400, label="share of time")
        ax.set_xticks(x, [r.regime for r in regimes])
        ax.set_ylim(0, 1)
        gap = diagnosis.gap_nominal_refit.get(loc.signal, math.nan)
        ax.set_title(
            f"{loc.signal}: held-out gap {100 * gap:.2f} % NRMSE after the re-fit; where it lives "
            "(each sample in one regime)",
            fontsize=9,
        )
    axes[0, 0].legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    paths["where"] = folder / "where.png"
    fig.savefig(paths["where"], dpi=90)
    plt.close(fig)


def _traces_figure(diagnosis: Diagnosis, folder: Path, plt: Any, paths: dict[str, Path]) -> None:
    """traces.png: the held-out traces where the re-fitted gap is largest."""
    signals = diagnosis.signals
    n = len(signals)
    traces = diagnosis.traces
    t = np.asarray(traces["time_s"])
    if t.size:
        # the 0.6 s stretch of the held-out data where the re-fitted gap is largest
        energy = np.zeros(t.size)
        for s in signals:
            d = traces["signals"][s]
            span = signal_range(np.asarray(d["measured"]), s)
            energy += ((d["measured"] - d["refit"]) / span) ** 2
        width = min(t.size, max(10, round(0.6 / max(t[1] - t[0], 1e-9)))) if t.size > 1 else 1
        if t.size > width:
            window_energy = np.convolve(np.nan_to_num(energy), np.ones(width), mode="valid")
            a = int(np.argmax(window_energy))
        else:
            a = 0
        b = a + width
        fig, axes = plt.subplots(n, 1, figsize=(9, 1.8 + 2.0 * n), squeeze=False, sharex=True)
        for ax, s in zip(axes[:, 0], signals, strict=True):
            d = traces["signals"][s]
            ax.plot(t[a:b], d["measured"][a:b], color="black", lw=1.0, label="measured")
            ax.plot(t[a:b], d["nominal"][a:b], color="tab:gray", lw=0.8, ls="--", label="config model")
            ax.plot(t[a:b], d["refit"][a:b], color="tab:blue", lw=0.8, label="nominal re-fit")
            if d["corrected"] is not None:
                ax.plot(t[a:b], d["corrected"][a:b], color="tab:red", lw=0.8, label=f"+ {traces['best']}")
            ax.set_ylabel(s, fontsize=8)
        axes[0, 0].legend(fontsize=7, ncol=4, loc="upper right")
        axes[-1, 0].set_xlabel("time, s (held-out data)")
        fig.tight_layout()
        paths["traces"] = folder / "traces.png"
        fig.savefig(paths["traces"], dpi=90)
        plt.close(fig)


def _spectrum_figure(diagnosis: Diagnosis, folder: Path, plt: Any, paths: dict[str, Path]) -> None:
    """spectrum.png: the residual's power spectrum per signal."""
    fig, ax = plt.subplots(figsize=(8, 3))
    for loc in diagnosis.locations:
        if loc.spectrum is not None:
            ax.semilogy(loc.spectrum.frequency_hz, loc.spectrum.power + 1e-30, lw=0.8, label=loc.signal)
    ax.set_xlabel("frequency, Hz")
    ax.set_ylabel("residual PSD (range-normalised)")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    fig.tight_layout()
    paths["spectrum"] = folder / "spectrum.png"
    fig.savefig(paths["spectrum"], dpi=90)
    plt.close(fig)


def _ranking_figure(diagnosis: Diagnosis, folder: Path, plt: Any, paths: dict[str, Path]) -> None:
    """ranking.png: every fitted candidate's held-out gap against the baseline's."""
    if diagnosis.ranking:
        fig, ax = plt.subplots(figsize=(8, 1.2 + 0.35 * len(diagnosis.ranking)))
        names = [e.name for e in diagnosis.ranking][::-1]
        gaps = [e.held_out.gap for e in diagnosis.ranking][::-1]
        colors = ["tab:red" if e.qualifies else "tab:gray" for e in diagnosis.ranking][::-1]
        ax.barh(names, [100 * g for g in gaps], color=colors)
        ax.axvline(100 * diagnosis.nominal_held_out.gap, color="tab:blue", ls="--", label="nominal re-fit")
        ax.set_xlabel("held-out gap, % NRMSE (rms over signals)")
        ax.legend(fontsize=7)
        fig.tight_layout()
        paths["ranking"] = folder / "ranking.png"
        fig.savefig(paths["ranking"], dpi=90)
        plt.close(fig)


def verdict_lines(diagnosis: Diagnosis) -> list[str]:
    """The answer, first, as the terminal tells it (``hil_plant.gap.story``): the verdict, the
    explanation with its size, what it closes, what it leaves where and where it makes things
    worse; then what remains above the noise floor per signal, and where the remainder lives."""
    told = story_lines(tell(diagnosis))
    verdict, *rest = told
    lines = [f"**{verdict[0].upper()}{verdict[1:]}.**", ""]
    lines += [f"- {line}" for line in rest]
    if diagnosis.verdict == "no_gap":
        lines += [
            "- no signal's held-out gap after the nominal re-fit stands above its noise floor by more "
            "than the model-form tolerance (0.6 % NRMSE): the model is as good as this data can tell"
        ]
    lines += ["", "What remains above the noise floor (held-out):", ""]
    lines += [*(f"- {line}" for line in remaining_lines(diagnosis)), ""]
    if diagnosis.model_floor:
        lines += [
            "Where the remainder lives (held-out, by signal and regime, above the model-form "
            "tolerance of the noise floor):",
            "",
            *(f"- {line}" for line in floor_lines(diagnosis)),
            "",
        ]
    return lines


def signal_table(diagnosis: Diagnosis, signal: str) -> list[str]:
    """One signal's held-out NRMSE at each stage, its excess over the noise floor, and the floor."""
    best = best_entry(diagnosis)
    floor = diagnosis.floors[signal]
    rows = [
        ("config model", diagnosis.gap_before[signal]),
        ("after the nominal re-fit", diagnosis.gap_nominal_refit[signal]),
    ]
    if best is not None:
        label = f"with {best.name}" + (
            ""
            if best.qualifies
            else " (explains its part)"
            if best.partly
            else " (most likely, in a form the library does not have)"
            if diagnosis.likely is not None and diagnosis.likely.effect == best.name
            else " (no size beyond its null: the nominal re-fit beside it)"
            if not best.sized
            else " (best candidate, does not qualify)"
        )
        rows.append((label, best.held_out.per_signal[signal]))
    lines = [
        f"### {signal}",
        "",
        "| model | held-out NRMSE | above the noise floor, NRMSE |",
        "|---|---|---|",
    ]
    lines += [f"| {name} | {_pct(gap)} | {_pct(excess(gap, floor))} |" for name, gap in rows]
    lines += [f"| noise floor | {_pct(floor)} | - |", ""]
    worse = refit_worse_lines(diagnosis).get(signal)
    if worse:
        lines += [worse, ""]
    return lines


def _opening_lines(diagnosis: Diagnosis) -> list[str]:
    """The title, the verdict, and what was compared on which runs."""
    lines: list[str] = [f"# Sim-to-real gap diagnosis: {diagnosis.plant}", ""]
    lines += verdict_lines(diagnosis)
    lines += [
        f"- config: `{diagnosis.config}`",
        f"- runs: {', '.join(f'`{r}`' for r in diagnosis.runs)}",
        f"- held out: {diagnosis.held_out}",
        f"- compared signals: {', '.join(diagnosis.signals)}",
    ]
    lines += [f"- not compared: {name}: {why}" for name, why in diagnosis.not_compared.items()]
    lines.append("")
    if diagnosis.withheld:
        lines += [
            f"Withheld on purpose: {', '.join(diagnosis.withheld)} (logged, but not shown to the "
            "diagnosis): the figures below are what the remaining signals alone reveal.",
            "",
        ]
    return lines


def _gap_lines(diagnosis: Diagnosis) -> list[str]:
    """The gap signal by signal, and the nominal re-fit that is the baseline."""
    lines: list[str] = []
    lines += ["## The gap, signal by signal (held-out data, NRMSE)", ""]
    for s in diagnosis.signals:
        lines += signal_table(diagnosis, s)
    lines += [
        "",
        "Nominal re-fit (drift of known parameters, not a missing effect), kept only where it does "
        "not grow the held-out error beyond the noise floor, signal by signal; the baseline every "
        "effect is judged against:",
        "",
    ]
    lines += [
        f"- `{k}` = {v:.6g}"
        + (f" (config {diagnosis.nominal_config[k]:.6g})" if k in diagnosis.nominal_config else "")
        for k, v in diagnosis.nominal_refit.items()
    ]
    lines += ["", *refit_lines(diagnosis)]
    return lines


def _floor_table_lines(diagnosis: Diagnosis) -> list[str]:
    """The model-form floor as a table, where there is one."""
    lines: list[str] = []
    if diagnosis.model_floor:
        lines += ["", "## The model-form floor", ""]
        lines += [
            "Where a gap lives that the explanation leaves (or the baseline, with none), per signal "
            "and regime of the held-out data: the excess over the noise floor in the regime (NRMSE "
            "on the signal's whole range) and its share of what is left.",
            "",
            "| signal | regime | share of time | baseline, NRMSE above the floor "
            "| left, NRMSE above the floor | share of what is left | explanation acts there |",
            "|---|---|---|---|---|---|---|",
        ]
        for cell in diagnosis.model_floor:
            lines.append(
                f"| {cell['signal']} | {cell['regime']} | {100 * cell['time_share']:.1f} % "
                f"| {_pct(cell['excess_baseline'])} | {_pct(cell['excess_left'])} "
                f"| {100 * cell['share_of_remainder']:.0f} % "
                f"| {'yes' if cell['explanation_acts'] else 'no'} |"
            )
    return lines


def _where_lines(diagnosis: Diagnosis, figures: dict[str, Path]) -> list[str]:
    """Where the gap lives: by regime, by stretch, by frequency."""
    lines: list[str] = []
    lines += ["", "## Where the gap lives", ""]
    if "where" in figures:
        lines += [f"![where]({figures['where'].name})", ""]
    tagged = ", ".join(f"{k} {100 * v:.1f} %" for k, v in diagnosis.regime_time.items() if v > 0)
    total = 100 * sum(diagnosis.regime_time.values())
    lines += [
        f"The regimes as tagged overlap (a reversal passes through low speed): their time shares, "
        f"{tagged}, add up to {total:.1f} %. The table gives each sample one regime, the first it "
        f"carries of {', '.join(PARTITION_ORDER)}: time shares that add up to 100 %. Shares and "
        "NRMSE over all the data, after the nominal re-fit.",
        "",
        "| signal | regime | share of time | share of time, as tagged | share of squared gap "
        "| NRMSE in regime |",
        "|---|---|---|---|---|---|",
    ]
    for loc in diagnosis.locations:
        overlapping = {r.regime: r.time_fraction for r in loc.regimes}
        for r in sorted(loc.partition or loc.regimes, key=lambda r: -r.share_of_gap):
            if r.time_fraction <= 0:
                continue
            lines.append(
                f"| {loc.signal} | {r.regime} | {100 * r.time_fraction:.1f} % "
                f"| {100 * overlapping.get(r.regime, math.nan):.1f} % | {100 * r.share_of_gap:.1f} % "
                f"| {_pct(r.nrmse)} |"
            )
    lines += ["", "Contiguous stretches carrying the largest shares of the gap:", ""]
    lines += ["| signal | regime | from, s | to, s | share of squared gap |", "|---|---|---|---|---|"]
    for w in diagnosis.stretches:
        lines.append(
            f"| {w['signal']} | {w['regime']} | {w['t_start_s']:.3f} | {w['t_end_s']:.3f} "
            f"| {100 * w['share_of_gap']:.1f} % |"
        )
    lines += ["", "Residual spectrum (lines, power by band, coherence with the inputs):", ""]
    for loc in diagnosis.locations:
        if loc.spectrum is None:
            continue
        bands = ", ".join(f"{k}: {100 * v:.0f} %" for k, v in loc.spectrum.band_share.items())
        coh = ", ".join(f"{k}: {v:.2f}" for k, v in loc.spectrum.coherence.items()) or "-"
        peaks = ", ".join(f"{f:.1f} Hz" for f in loc.spectrum.peaks_hz) or "-"
        lines.append(f"- {loc.signal}: lines {peaks}; bands {bands}; coherence {coh}")
    if "spectrum" in figures:
        lines += ["", f"![spectrum]({figures['spectrum'].name})"]
    return lines


def _which_effect_lines(diagnosis: Diagnosis, figures: dict[str, Path]) -> list[str]:
    """The screen, the fitted candidates ranked, their parameters, and what the data cannot tell apart."""
    lines: list[str] = []
    lines += [
        "",
        "## Which effect",
        "",
        "Screen (linearised: the share of the fit windows' squared gap, left by the nominal parameters, "
        "that the effect removes):",
        "",
    ]
    lines += ["| effect | share of squared gap explained | what it is |", "|---|---|---|"]
    for c in diagnosis.screen:
        lines.append(f"| {c.effect_id} | {100 * c.explained:.1f} % | {describe(c.effect_id)} |")
    if diagnosis.not_applicable:
        lines += [
            "",
            "Not carried by this plant: "
            + "; ".join(f"{k} ({v})" for k, v in diagnosis.not_applicable.items()),
        ]
    lines += ["", "Fitted candidates, ranked on held-out data:", ""]
    if diagnosis.ranking:
        header = (
            "| rank | effect | "
            + " | ".join(f"{s} NRMSE" for s in diagnosis.signals)
            + " | shrink of the gap | of the excess closed | qualifies |"
        )
        lines += [header, "|" + "---|" * (5 + len(diagnosis.signals))]
        for i, e in enumerate(diagnosis.ranking, 1):
            per = " | ".join(_pct(e.held_out.per_signal[s]) for s in diagnosis.signals)
            standing = "yes" if e.qualifies else "partly" if e.partly else "no" if e.sized else "no size"
            closed = f"{e.shrink_pct:.1f} % | {e.closed_excess_pct:.1f} %"
            lines.append(f"| {i} | {e.name} | {per} | {closed} | {standing} |")
        if any(not e.sized for e in diagnosis.ranking):
            lines += [
                "",
                "No size: no magnitude of the effect stands beyond its null (its fitted value is the null, "
                "or its 95 % interval holds it): what its entry closes is the nominal parameters' re-fit "
                "beside it, and it ranks after every entry with a size.",
            ]
        if "ranking" in figures:
            lines += ["", f"![ranking]({figures['ranking'].name})"]
        lines += ["", "Parameters with 95 % intervals:", ""]
        for e in diagnosis.ranking:
            lines.append(f"- **{e.name}**" + (f" ({'; '.join(e.notes)})" if e.notes else ""))
            for k, v in e.params.items():
                lo, hi = e.ci.get(k, (math.nan, math.nan))
                lines.append(f"  - `{k}` = {v:.6g} [{lo:.4g}, {hi:.4g}]")
    else:
        lines.append("No candidate was fitted (no gap above the noise floor and tolerance).")
    if diagnosis.indistinguishable:
        lines += [
            "",
            "The data cannot tell these apart: "
            + "; ".join(" / ".join(p) for p in diagnosis.indistinguishable),
        ]
    return lines


def _shrink_lines(diagnosis: Diagnosis, figures: dict[str, Path]) -> list[str]:
    """How far the explanation shrinks the gap, per signal and regime: the same entry and the same
    regimes (each sample in one) as the verdict and the model-form floor."""
    lines: list[str] = []
    lines += ["", "## How far the gap shrinks (held-out, per regime)", ""]
    best = best_entry(diagnosis)
    baseline = diagnosis.nominal_held_out
    if best is not None and baseline is not None:
        lines += [
            f"With **{best.name}**, each held-out sample in one regime (as in the model-form floor); "
            "the excess over the noise floor, NRMSE on the signal's whole range:",
            "",
            "| signal | regime | share of time | nominal re-fit | with the effect | |",
            "|---|---|---|---|---|---|",
        ]
        for s in diagnosis.signals:
            for regime, value in best.held_out.cell_excess.get(s, {}).items():
                before = baseline.cell_excess.get(s, {}).get(regime, math.nan)
                share = best.held_out.time_share.get(regime, 0.0)
                change = (
                    "worse" if value > before + TOLERANCE else "better" if value < before - TOLERANCE else ""
                )
                lines.append(
                    f"| {s} | {regime} | {100 * share:.1f} % | {_pct(before)} | {_pct(value)} | {change} |"
                )
    if "traces" in figures:
        lines += ["", f"![traces]({figures['traces'].name})"]
    return lines


def _cost_lines(diagnosis: Diagnosis) -> list[str]:
    """What the diagnosis cost, and the runs' notes."""
    lines: list[str] = []
    lines += ["", "## Cost", ""]
    lines += [f"- {k}: {v:.2f} s" for k, v in diagnosis.timings.items()]
    lines.append(f"- frames simulated: {diagnosis.frames_simulated}")
    if diagnosis.notes:
        lines += ["", "Notes: " + "; ".join(diagnosis.notes)]
    return lines


def _markdown(diagnosis: Diagnosis, figures: dict[str, Path]) -> str:
    """report.md: the answer first, then the gap signal by signal, where it lives, which effect
    explains it, how far it shrinks, and what the diagnosis cost."""
    lines = [
        *_opening_lines(diagnosis),
        *_gap_lines(diagnosis),
        *_floor_table_lines(diagnosis),
        *_where_lines(diagnosis, figures),
        *_which_effect_lines(diagnosis, figures),
        *_shrink_lines(diagnosis, figures),
        *_cost_lines(diagnosis),
    ]
    return "\n".join(lines) + "\n"


def _html(markdown: str, figures: dict[str, Path]) -> str:
    """A small Markdown subset to HTML (headings, lists, tables, images embedded)."""
    out = [
        "<!DOCTYPE html><html><head><meta charset='utf-8'><title>gap diagnosis</title>",
        "<style>body{font-family:sans-serif;max-width:60em;margin:auto}table{border-collapse:collapse}"
        "td,th{border:1px solid #bbb;padding:2px 6px;font-size:90%}</style></head><body>",
    ]
    images = {p.name: p for p in figures.values()}
    in_table = False
    in_list = False
    for line in markdown.splitlines():
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            if all(set(c) <= {"-"} for c in cells):
                continue
            if not in_table:
                out.append("<table>")
                in_table = True
                out.append("<tr>" + "".join(f"<th>{_inline(c)}</th>" for c in cells) + "</tr>")
                continue
            out.append("<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in cells) + "</tr>")
            continue
        if in_table:
            out.append("</table>")
            in_table = False
        if line.lstrip().startswith("- "):
            if not in_list:
                out.append("<ul>")
                in_list = True
            out.append(f"<li>{_inline(line.lstrip()[2:])}</li>")
            continue
        if in_list:
            out.append("</ul>")
            in_list = False
        if line.startswith("!["):
            name = line[line.index("(") + 1 : line.rindex(")")]
            if name in images:
                data = base64.b64encode(images[name].read_bytes()).decode("ascii")
                out.append(f"<p><img alt='{html.escape(name)}' src='data:image/png;base64,{data}'></p>")
            continue
        if line.startswith("# "):
            out.append(f"<h1>{_inline(line[2:])}</h1>")
        elif line.startswith("## "):
            out.append(f"<h2>{_inline(line[3:])}</h2>")
        elif line.startswith("### "):
            out.append(f"<h3>{_inline(line[4:])}</h3>")
        elif line.strip():
            out.append(f"<p>{_inline(line)}</p>")
    if in_table:
        out.append("</table>")
    if in_list:
        out.append("</ul>")
    out.append("</body></html>")
    return "\n".join(out)


def _inline(text: str) -> str:
    escaped = html.escape(text)
    parts = escaped.split("**")
    escaped = "".join(f"<b>{p}</b>" if i % 2 else p for i, p in enumerate(parts))
    parts = escaped.split("`")
    return "".join(f"<code>{p}</code>" if i % 2 else p for i, p in enumerate(parts))


def write_report(diagnosis: Diagnosis, folder: str | Path) -> dict[str, Path]:
    """Write report.md, report.html, diagnosis.json and the figures into ``folder``."""
    target = Path(folder)
    target.mkdir(parents=True, exist_ok=True)
    data = diagnosis.to_json()
    figures = _figures(diagnosis, target)
    markdown = _markdown(diagnosis, figures)
    (target / "report.md").write_text(markdown, encoding="utf-8")
    (target / "report.html").write_text(_html(markdown, figures), encoding="utf-8")
    (target / "diagnosis.json").write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    return {
        "report.md": target / "report.md",
        "report.html": target / "report.html",
        "diagnosis.json": target / "diagnosis.json",
        **figures,
    }
