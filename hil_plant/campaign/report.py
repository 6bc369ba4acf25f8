"""``DIR/report.html`` of a campaign: pass/fail over the axes, the worst points first.

* a scatter of every point over its varied quantities, two at a time (pass green, fail red, an
  error black), or over the one there is against its worst criterion's value/limit, as a PNG in
  ``DIR/plots/`` (the acceptance report's way);
* the pass rate by value of each discrete axis (plan, controller, fault script) that has several;
* every point, worst first (failed before passed, then by value over limit), with its inputs, its
  worst criterion and a link to its acceptance report when it failed.

The page reuses the acceptance report's HTML (``html_page``, ``html_table``).
"""

from __future__ import annotations

import html
import itertools
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hil_plant.acceptance.report import html_page, html_table
from hil_plant.campaign.spec import CampaignSpec

__all__ = ["REPORT_HTML", "worst_first", "write_report"]

REPORT_HTML = "report.html"
PLOT_PNG = "plots/pass_fail.png"
MAX_SCATTER_VARIABLES = 4


def _badness(record: dict[str, Any]) -> tuple[int, float, int]:
    ratio = record.get("worst_ratio")
    value = math.inf if ratio is None and not record.get("passed") else (ratio or 0.0)
    return (1 if record.get("passed") else 0, -value, int(record["index"]))


def worst_first(records: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Failed before passed, then the largest value over limit first, then point order."""
    return sorted(records, key=_badness)


def _colour(record: dict[str, Any]) -> str:
    if record.get("error"):
        return "black"
    return "#2a8a43" if record.get("passed") else "#b3261e"


def _scatter(out: Path, spec: CampaignSpec, records: Sequence[dict[str, Any]]) -> str | None:
    names = [v.name for v in spec.variables][:MAX_SCATTER_VARIABLES]
    # a log-uniform factor (x0.3 .. x3) reads on a log axis: as much room below 1 as above
    logarithmic = {
        v.name for v in spec.variables if v.distribution is not None and v.distribution.name == "loguniform"
    }
    if not names or not records:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pairs = list(itertools.combinations(names, 2)) if len(names) > 1 else [(names[0], None)]
    columns = min(3, len(pairs))
    rows = math.ceil(len(pairs) / columns)
    figure, axes = plt.subplots(rows, columns, figsize=(4.2 * columns, 3.6 * rows), squeeze=False)
    colours = [_colour(r) for r in records]
    for ax, (x_name, y_name) in zip(axes.flat, pairs, strict=False):
        x = [_shown(x_name, r["inputs"].get(x_name)) for r in records]
        if y_name is None:
            y = [r.get("worst_ratio") if r.get("worst_ratio") is not None else math.nan for r in records]
            ax.axhline(1.0, color="grey", lw=0.8, ls="--")
            ax.set_ylabel("worst criterion: value / limit")
        else:
            y = [_shown(y_name, r["inputs"].get(y_name)) for r in records]
            ax.set_ylabel(display_unit(y_name)[0])
            if y_name in logarithmic:
                ax.set_yscale("log")
        ax.scatter(x, y, c=colours, s=18, edgecolors="none")
        ax.set_xlabel(display_unit(x_name)[0])
        if x_name in logarithmic:
            ax.set_xscale("log")
        ax.grid(True, alpha=0.3)
    for ax in list(axes.flat)[len(pairs) :]:
        ax.set_visible(False)
    passed = sum(1 for r in records if r.get("passed"))
    figure.suptitle(f"{spec.name}: {passed} of {len(records)} points passed (green pass, red fail)")
    figure.tight_layout()
    path = out / PLOT_PNG
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=90)
    plt.close(figure)
    return PLOT_PNG


def _by_axis(spec: CampaignSpec, records: Sequence[dict[str, Any]]) -> list[str]:
    variables = {v.name for v in spec.variables}
    keys = [k for k in (records[0]["inputs"] if records else {}) if k not in variables and k != "sample"]
    body = []
    for key in keys:
        groups: dict[str, list[bool]] = {}
        for r in records:
            groups.setdefault(str(r["inputs"].get(key)), []).append(bool(r.get("passed")))
        if len(groups) < 2:
            continue
        rows = [
            [value, f"{sum(v)} of {len(v)}", f"{100 * sum(v) / len(v):.1f} %"] for value, v in groups.items()
        ]
        body += [f"<h2>By {html.escape(key)}</h2>", html_table([key, "passed", "pass rate"], rows)]
    return body


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return "" if value is None else str(value)


#: SI suffixes of parameter names and the unit an engineer reads them in: (suffix, unit, factor)
_DISPLAY_UNITS: tuple[tuple[str, str, float], ...] = (("_Pa", "bar", 1.0e-5), ("_m3_s", "l/min", 6.0e4))


def display_unit(name: str) -> tuple[str, float]:
    """How the report shows a variable named ``name``: its label and the factor from SI. A supply
    swept in Pa reads in bar, as every pressure of the readings and plans does."""
    for suffix, unit, factor in _DISPLAY_UNITS:
        if name.endswith(suffix):
            return f"{name[: -len(suffix)]} [{unit}]", factor
    return name, 1.0


def _shown(name: str, value: Any) -> Any:
    factor = display_unit(name)[1]
    return value * factor if isinstance(value, float) and factor != 1.0 else value


def write_report(
    out_dir: str | Path, spec: CampaignSpec, records: Sequence[dict[str, Any]], summary: dict[str, Any]
) -> Path:
    """Write ``DIR/report.html`` (module docstring); its path."""
    out = Path(out_dir)
    plot = _scatter(out, spec, records)
    ordered = worst_first(records)
    passed = sum(1 for r in records if r.get("passed"))
    body = [
        f"<h1>Campaign {html.escape(spec.name)}</h1>",
        f"<p>{html.escape(spec.description)}</p>" if spec.description else "",
        f"<p>Spec <code>{html.escape(spec.path)}</code>, produce <b>{spec.produce}</b>, seed {spec.seed}; "
        f"{len(records)} of {summary.get('points_total', len(records))} points finished, "
        f"<b>{passed} passed</b> ({100 * passed / max(len(records), 1):.1f} %); "
        f"wall {summary.get('wall_s', 0):.1f} s on {summary.get('workers', '?')} workers.</p>",
    ]
    if summary.get("lost"):
        lost = html.escape(", ".join(summary["lost"]))
        body.append(f"<p>Lost (their workers died too often; run again to retry): {lost}</p>")
    if plot:
        body.append(f'<h2>Pass/fail over the axes</h2>\n<img src="{plot}" alt="pass/fail scatter">')
    body += _by_axis(spec, records)
    inputs = list(ordered[0]["inputs"]) if ordered else []
    headers = ["point", "verdict", "worst criterion", "value/limit", *(display_unit(k)[0] for k in inputs)]
    headers.append("failures")
    rows: list[list[str]] = []
    classes: list[str] = []
    for r in ordered:
        verdict = "error" if r.get("error") else ("pass" if r.get("passed") else "FAIL")
        why = r.get("error") or "; ".join(r.get("failures", [])[:3])
        rows.append(
            [r["id"], verdict, r.get("worst_criterion") or "", _fmt(r.get("worst_ratio")),
             *(_fmt(_shown(k, r["inputs"].get(k))) for k in inputs), why]
        )  # fmt: skip
        classes.append("pass" if r.get("passed") else "fail")
    table = html_table(headers, rows, classes)
    # each failing point's id links to its acceptance report
    for r in ordered:
        if r.get("report"):
            cell = f"<td>{html.escape(r['id'])}</td>"
            table = table.replace(
                cell, f'<td><a href="{html.escape(r["report"])}">{html.escape(r["id"])}</a></td>', 1
            )
    # a wide table (many axes, long failure lists) scrolls inside the page, not past its edge
    body += ["<h2>Points, worst first</h2>", f'<div style="overflow-x: auto; max-width: 100%">{table}</div>']
    path = out / REPORT_HTML
    path.write_text(html_page(f"campaign {spec.name}", [b for b in body if b]), encoding="utf-8")
    return path
