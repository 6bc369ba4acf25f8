"""The diagnosis report: ``report.md``, ``report.html`` (self-contained, plots embedded) and
``diagnosis.json`` in one folder.

Figures (PNG beside the reports, matplotlib's Agg backend so no display is needed):

- ``where.png``: the residual-by-regime picture: for each signal, the share of its squared gap in
  each regime against the regime's share of time (a bar above its time mark means the gap is
  concentrated there);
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

from hil_plant.gap.diagnosis import Diagnosis
from hil_plant.gap.effects import describe
from hil_plant.gap.regimes import REGIMES


def _pct(value: float | None) -> str:
    if value is None or not math.isfinite(value):
        return "-"
    return f"{100.0 * value:.2f} %"


def _figures(diagnosis: Diagnosis, folder: Path) -> dict[str, Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths: dict[str, Path] = {}
    signals = diagnosis.signals
    n = len(signals)

    fig, axes = plt.subplots(n, 1, figsize=(8, 1.8 + 1.6 * n), squeeze=False)
    for ax, loc in zip(axes[:, 0], diagnosis.locations, strict=True):
        shares = [r.share_of_gap for r in loc.regimes]
        times = [r.time_fraction for r in loc.regimes]
        x = np.arange(len(REGIMES))
        ax.bar(x, shares, color="tab:red", alpha=0.75, label="share of squared gap")
        ax.scatter(x, times, color="black", marker="_", s=400, label="share of time")
        ax.set_xticks(x, REGIMES)
        ax.set_ylim(0, 1)
        gap = diagnosis.gap_nominal_refit.get(loc.signal, math.nan)
        ax.set_title(f"{loc.signal}: held-out gap {100 * gap:.2f} % NRMSE; where it lives", fontsize=9)
    axes[0, 0].legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    paths["where"] = folder / "where.png"
    fig.savefig(paths["where"], dpi=90)
    plt.close(fig)

    traces = diagnosis.traces
    t = np.asarray(traces["time_s"])
    if t.size:
        # the 0.6 s stretch of the held-out data where the re-fitted gap is largest
        energy = np.zeros(t.size)
        for s in signals:
            d = traces["signals"][s]
            span = float(np.ptp(d["measured"])) or 1.0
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

    fig, ax = plt.subplots(figsize=(8, 3))
    for loc in diagnosis.locations:
        if loc.spectrum is not None:
            ax.semilogy(loc.spectrum.frequency_hz, loc.spectrum.power + 1e-30, lw=0.8, label=loc.signal)
    ax.set_xlabel("frequency, Hz")
    ax.set_ylabel("residual PSD (range-normalised)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    paths["spectrum"] = folder / "spectrum.png"
    fig.savefig(paths["spectrum"], dpi=90)
    plt.close(fig)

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
    return paths


def _markdown(diagnosis: Diagnosis, data: dict[str, Any], figures: dict[str, Path]) -> str:
    lines = [f"# Sim-to-real gap diagnosis: {diagnosis.plant}", ""]
    lines += [
        f"- config: `{diagnosis.config}`",
        f"- runs: {', '.join(f'`{r}`' for r in diagnosis.runs)}",
        f"- held out: {diagnosis.held_out}",
        f"- compared signals: {', '.join(diagnosis.signals)}",
        f"- **verdict: {diagnosis.verdict}**",
        "",
    ]
    if diagnosis.withheld:
        lines += [
            f"Withheld on purpose: {', '.join(diagnosis.withheld)} (logged, but not shown to the "
            "diagnosis): the figures below are what the remaining signals alone reveal.",
            "",
        ]
    if diagnosis.verdict == "no_gap":
        lines += [
            "No signal's held-out gap after the nominal re-fit stands above its noise floor by more "
            "than the model-form tolerance: the model is as good as this data can tell.",
            "",
        ]
    elif diagnosis.verdict == "unexplained":
        lines += [
            "There is a gap, but no effect of the library (alone or in pairs) closes enough of it on "
            "held-out data: the cause is probably outside the library. The ranking below says what "
            "came closest.",
            "",
        ]
    if diagnosis.ranking and diagnosis.verdict == "explained":
        best = next(e for e in diagnosis.ranking if e.qualifies)
        lines += [
            f"The gap is best explained by **{best.name}** ({'; '.join(describe(x) for x in best.effects)}): "
            f"it closes {best.shrink_pct:.1f} % of the held-out gap ({best.closed_excess_pct:.1f} % of "
            "the part above the noise floor).",
            "",
        ]
    lines += ["## How big the gap is (held-out data)", ""]
    lines += ["| signal | config model | nominal re-fit | noise floor |", "|---|---|---|---|"]
    for s in diagnosis.signals:
        lines.append(
            f"| {s} | {_pct(diagnosis.gap_before[s])} | {_pct(diagnosis.gap_nominal_refit[s])} "
            f"| {_pct(diagnosis.floors[s])} |"
        )
    lines += ["", "Nominal re-fit (drift of known parameters, not a missing effect):", ""]
    lines += [f"- `{k}` = {v:.6g}" for k, v in diagnosis.nominal_refit.items()]
    lines += ["", "## Where the gap lives", ""]
    if "where" in figures:
        lines += [f"![where]({figures['where'].name})", ""]
    lines += ["| signal | regime | time share | gap share | NRMSE in regime |", "|---|---|---|---|---|"]
    for loc in diagnosis.locations:
        for r in sorted(loc.regimes, key=lambda r: -r.share_of_gap):
            if r.time_fraction <= 0:
                continue
            lines.append(
                f"| {loc.signal} | {r.regime} | {100 * r.time_fraction:.1f} % | {100 * r.share_of_gap:.1f} % "
                f"| {_pct(r.nrmse)} |"
            )
    lines += ["", "Contiguous stretches carrying the largest shares of the gap:", ""]
    lines += ["| signal | regime | from, s | to, s | share |", "|---|---|---|---|---|"]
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
    lines += ["", "## Which effect", "", "Screen (linearised, share of the fit windows' squared gap):", ""]
    lines += ["| effect | explained | what it is |", "|---|---|---|"]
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
            "| rank | effect | " + " | ".join(diagnosis.signals) + " | shrink | excess closed | qualifies |"
        )
        lines += [header, "|" + "---|" * (5 + len(diagnosis.signals))]
        for i, e in enumerate(diagnosis.ranking, 1):
            per = " | ".join(_pct(e.held_out.per_signal[s]) for s in diagnosis.signals)
            lines.append(
                f"| {i} | {e.name} | {per} | {e.shrink_pct:.1f} % | {e.closed_excess_pct:.1f} % "
                f"| {'yes' if e.qualifies else 'no'} |"
            )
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
    lines += ["", "## How far the gap shrinks (held-out, per regime)", ""]
    if diagnosis.ranking:
        best = diagnosis.ranking[0]
        lines += [
            f"Best: **{best.name}**",
            "",
            "| signal | regime | nominal re-fit | with the effect |",
            "|---|---|---|---|",
        ]
        for s in diagnosis.signals:
            for regime, value in best.held_out.by_regime[s].items():
                before = diagnosis.nominal_held_out.by_regime[s].get(regime, math.nan)
                lines.append(f"| {s} | {regime} | {_pct(before)} | {_pct(value)} |")
    if "traces" in figures:
        lines += ["", f"![traces]({figures['traces'].name})"]
    lines += ["", "## Cost", ""]
    lines += [f"- {k}: {v:.2f} s" for k, v in diagnosis.timings.items()]
    lines.append(f"- frames simulated: {diagnosis.frames_simulated}")
    if diagnosis.notes:
        lines += ["", "Notes: " + "; ".join(diagnosis.notes)]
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
    markdown = _markdown(diagnosis, data, figures)
    (target / "report.md").write_text(markdown, encoding="utf-8")
    (target / "report.html").write_text(_html(markdown, figures), encoding="utf-8")
    (target / "diagnosis.json").write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    return {
        "report.md": target / "report.md",
        "report.html": target / "report.html",
        "diagnosis.json": target / "diagnosis.json",
        **figures,
    }
