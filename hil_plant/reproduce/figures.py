"""PNG figures of the reproduction, drawn with matplotlib's Agg canvas.

The object API (``Figure`` with a ``FigureCanvasAgg``) is used instead of pyplot: it needs no
display, leaves matplotlib's global backend alone for whoever imported it before, and keeps no
figure alive after saving.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from hil_plant.reproduce.results import FigureSpec

PANEL_HEIGHT_IN = 2.6
FIGURE_WIDTH_IN = 8.0
DPI = 110
CAPTION_WIDTH_CHARS = 140


def save_figure(spec: FigureSpec, out_dir: Path) -> Path:
    """Draw ``spec`` as stacked panels sharing the time axis; returns the PNG's path."""
    n_panels = len(spec.panels)
    figure = Figure(figsize=(FIGURE_WIDTH_IN, 0.9 + PANEL_HEIGHT_IN * n_panels), layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.subplots(n_panels, 1, sharex=True, squeeze=False)[:, 0]
    for ax, panel in zip(axes, spec.panels, strict=True):
        for trace in panel.traces:
            ax.plot(trace.time_s, trace.values, trace.linestyle, label=trace.label, linewidth=1.3)
        ax.set_ylabel(panel.ylabel)
        ax.grid(True, alpha=0.3)
        if any(trace.label for trace in panel.traces):
            ax.legend(loc="best", fontsize=8)
    axes[-1].set_xlabel(spec.panels[-1].xlabel)
    figure.suptitle(spec.title, fontsize=10)
    if spec.caption:
        # the operating point and inputs chosen where the paper is silent, under the plot; a
        # supxlabel so that the constrained layout makes room for it
        figure.supxlabel(textwrap.fill(spec.caption, CAPTION_WIDTH_CHARS), fontsize=7.5)
    path = out_dir / f"{spec.key}.png"
    figure.savefig(path, dpi=DPI)
    return path
