"""A campaign's output folder: every finished point at once, resume, and the table of results.

::

    DIR/campaign.json          the spec's name, file and digest (``CampaignSpec.digest``)
    DIR/points/<id>.json       one finished point: inputs, verdict, outputs, its run
    DIR/points/<id>/           a failing acceptance point's report (report.html, junit.xml, ...)
    DIR/results.parquet        one row per finished point (results.csv where pyarrow is missing)
    DIR/report.html            hil_plant.campaign.report

A point's JSON is written last, by a rename, after its report: a point whose JSON is there is
complete, so a campaign stopped at any moment (Ctrl-C, a lost worker, a lost client) keeps what
finished, and the next run with the same ``--out`` runs only the others. A folder made from another
spec (its digest differs: the spec or a file it names changed) is refused; results of two specs
never mix.
"""

from __future__ import annotations

import csv
import json
import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hil_plant.acceptance.report import _json_safe  # one rule for NaN in JSON: null
from hil_plant.campaign.spec import CampaignSpec
from hil_plant.errors import ConfigError

__all__ = ["CAMPAIGN_JSON", "POINTS_DIR", "CampaignStore", "result_row", "write_results"]

CAMPAIGN_JSON = "campaign.json"
POINTS_DIR = "points"
RESULTS_PARQUET = "results.parquet"
RESULTS_CSV = "results.csv"


def _write_atomic(path: Path, data: bytes) -> None:
    partial = path.with_name(path.name + ".partial")
    partial.write_bytes(data)
    os.replace(partial, path)


class CampaignStore:
    """The output folder of one spec (module docstring)."""

    def __init__(self, out_dir: str | Path, spec: CampaignSpec) -> None:
        self.root = Path(out_dir)
        self.points_dir = self.root / POINTS_DIR
        self.spec = spec
        marker = self.root / CAMPAIGN_JSON
        if marker.is_file():
            try:
                known = json.loads(marker.read_text(encoding="utf-8"))
            except (OSError, ValueError) as err:
                raise ConfigError(str(marker), f"unreadable: {err}") from None
            if known.get("digest") != spec.digest:
                raise ConfigError(
                    str(self.root),
                    f"holds campaign {known.get('name')!r} from {known.get('spec')}, made from another spec "
                    "(or a file it names changed): give a new --out, or remove the folder",
                )
        elif self.root.exists() and any(self.root.iterdir()):
            raise ConfigError(str(self.root), "exists and is not a campaign's folder: give a new --out")
        self.points_dir.mkdir(parents=True, exist_ok=True)
        if not marker.is_file():
            document = {
                "name": spec.name,
                "spec": spec.path,
                "digest": spec.digest,
                "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            }
            _write_atomic(marker, (json.dumps(document, indent=1) + "\n").encode())

    def finished(self) -> dict[str, dict[str, Any]]:
        """The points already done, by id (a JSON that does not read is a point to run again)."""
        done: dict[str, dict[str, Any]] = {}
        for path in sorted(self.points_dir.glob("*.json")):
            try:
                record = json.loads(path.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                continue
            if isinstance(record, dict) and record.get("id") == path.stem:
                done[path.stem] = record
        return done

    def write_point(self, record: dict[str, Any], files: dict[str, bytes]) -> None:
        """One finished point: its report's files first, then its JSON (module docstring)."""
        point_id = str(record["id"])
        if files:
            folder = self.points_dir / point_id
            for name, data in files.items():
                path = folder / name
                if folder.resolve() not in path.resolve().parents:
                    continue  # a report writes inside its own folder only
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_bytes(data)
            record["report"] = f"{POINTS_DIR}/{point_id}/report.html" if "report.html" in files else None
        text = json.dumps(_json_safe(record), indent=1, sort_keys=False) + "\n"
        _write_atomic(self.points_dir / f"{point_id}.json", text.encode())


def result_row(record: dict[str, Any]) -> dict[str, Any]:
    """One row of the results table: the point, its verdict, its inputs, then its outputs."""
    row: dict[str, Any] = {
        "point": record["id"],
        "index": record["index"],
        "passed": record["passed"],
        "error": record.get("error"),
        "worst_ratio": record.get("worst_ratio"),
        "worst_criterion": record.get("worst_criterion"),
        "wall_s": record.get("run", {}).get("wall_s"),
        "run_id": record.get("run", {}).get("run_id"),
    }
    row.update(record.get("inputs", {}))
    row.update(record.get("outputs", {}))
    return row


def write_results(out_dir: str | Path, records: Sequence[dict[str, Any]]) -> Path:
    """``results.parquet`` (pyarrow), else ``results.csv``: one row per point, in point order."""
    rows = [result_row(r) for r in sorted(records, key=lambda r: int(r["index"]))]
    columns: dict[str, None] = {}
    for row in rows:
        columns.update(dict.fromkeys(row))
    out = Path(out_dir)
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        path = out / RESULTS_CSV
        with path.open("w", newline="", encoding="utf-8") as stream:
            writer = csv.DictWriter(stream, fieldnames=list(columns), restval="")
            writer.writeheader()
            for row in rows:
                writer.writerow({k: "" if v is None else v for k, v in row.items()})
        (out / RESULTS_PARQUET).unlink(missing_ok=True)
        return path
    table = pa.Table.from_pylist([{name: row.get(name) for name in columns} for row in rows])
    path = out / RESULTS_PARQUET
    pq.write_table(table, path)
    (out / RESULTS_CSV).unlink(missing_ok=True)
    return path
