"""What a reproduction study produces: rows of paper-vs-model numbers and the data of one figure.

A row compares one number or trend a paper states with the model's value from a simulation run in
the same command. ``agrees`` is ``yes``, ``partly`` or ``no``; a row that is not ``yes`` carries a
note saying why. ``values`` keeps the measured numbers (SI-ish units in the keys) for tests and
scripts; ``rows.json`` writes the display fields only.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from hil_plant.models.base import FloatArray

Agreement = Literal["yes", "partly", "no"]
AGREEMENTS: tuple[Agreement, ...] = ("yes", "partly", "no")
JSON_FIELDS = ("id", "paper", "statement", "paper_value", "model_value", "agrees", "note")


@dataclass(frozen=True)
class Row:
    """One paper statement next to the model's value."""

    id: str
    paper: str
    statement: str
    paper_value: str
    model_value: str
    agrees: Agreement
    note: str = ""
    values: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.agrees not in AGREEMENTS:
            raise ValueError(f"row {self.id}: agrees must be one of {AGREEMENTS}, got {self.agrees!r}")
        if self.agrees != "yes" and not self.note:
            raise ValueError(f"row {self.id}: a row that does not agree needs a note saying why")

    def as_json(self) -> dict[str, str]:
        return {name: str(getattr(self, name)) for name in JSON_FIELDS}


@dataclass(frozen=True)
class Trace:
    """One line of a panel."""

    label: str
    time_s: FloatArray
    values: FloatArray
    linestyle: str = "-"  # a matplotlib format string ("-", "k--")


@dataclass(frozen=True)
class Panel:
    """One subplot: a y-axis label with its unit and the traces drawn on it."""

    ylabel: str
    traces: tuple[Trace, ...]
    xlabel: str = "time (s)"


@dataclass(frozen=True)
class FigureSpec:
    """A figure that corresponds to a paper's figure; ``key`` is the PNG file's stem."""

    key: str
    title: str
    panels: tuple[Panel, ...]
    caption: str = ""


@dataclass(frozen=True)
class StudyResult:
    """The figure of one study (None for row-only studies) and its rows."""

    figure: FigureSpec | None
    rows: tuple[Row, ...]
