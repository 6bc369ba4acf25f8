"""``hil-plant diagnose``: where a model disagrees with recorded runs, which unmodelled effect causes
it, and how far the gap shrinks once that effect is added (``hil_plant.gap``)."""

from __future__ import annotations

import argparse
import time
from typing import TYPE_CHECKING, Any

from hil_plant.subcommands.human import add_json_option, report

if TYPE_CHECKING:
    from hil_plant.gap.result import Diagnosis


def add_subparser(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "diagnose",
        description=(
            "Compare recorded runs (CSV: time_s, the commands logged, the readings) with the plant "
            "model, localise the gap by signal and regime, screen and fit the library of unmodelled "
            "effects, and rank them on held-out data (the last run, or the later 40 % of one run)."
        ),
    )
    parser.add_argument("config", help="plant config YAML, or a rig's name for its shipped one")
    parser.add_argument(
        "--measured", action="append", required=True, metavar="FILE.csv", help="recorded run; repeatable"
    )
    parser.add_argument("--report", metavar="DIR", help="write report.md, report.html, diagnosis.json here")
    parser.add_argument(
        "--withhold",
        action="append",
        default=[],
        metavar="SIGNAL",
        help="leave a logged reading out of the comparison (what a rig without that sensor would see)",
    )
    parser.add_argument(
        "--held-out-fraction", type=float, default=0.4, help="share of a single run held out (default 0.4)"
    )
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="fit the candidate effects as tasks on the Dask cluster at ADDRESS (tcp://host:8786) "
        "instead of two forked processes",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    add_json_option(parser)
    parser.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from hil_plant.config import load_config, resolve_config
    from hil_plant.errors import ConfigError
    from hil_plant.gap.data import read_measured
    from hil_plant.gap.diagnosis import diagnose
    from hil_plant.gap.options import Options
    from hil_plant.gap.plants import gap_plant

    if not 0.05 <= args.held_out_fraction <= 0.8:
        raise ConfigError("--held-out-fraction", f"must be within 0.05..0.8, got {args.held_out_fraction}")
    config = load_config(resolve_config(args.config))
    try:
        plant = gap_plant(config.rig.name)
    except KeyError as err:
        raise ConfigError(config.path, str(err.args[0])) from None
    model = config.model
    runs = [
        read_measured(
            path, model.input_names, config.initial_inputs, plant.required_inputs, model.output_names
        )
        for path in args.measured
    ]
    from sys import stderr

    for run in runs:
        for name, why in run.missing_readings.items():
            # a reading left out must not pass unnoticed: a renamed column is not a missing sensor
            stderr.write(f"note: {run.path}: {name} is not compared: {why}\n")
    started = time.perf_counter()
    options = Options(
        held_out_fraction=args.held_out_fraction,
        exclude_signals=tuple(args.withhold),
        quiet=args.quiet,
        scheduler=args.scheduler,
    )
    diagnosis = diagnose(plant, config.params, runs, options, config.path)
    wall_s = time.perf_counter() - started
    if args.report:
        from hil_plant.gap.report import write_report

        write_report(diagnosis, args.report)
    summary, lines = told(diagnosis)
    summary.update({"wall_s": round(wall_s, 2), "report": args.report})
    where = [f"  report: {args.report}"] if args.report else []
    report(args, summary, lambda _: [*lines, f"  wall: {wall_s:.1f} s", *where])
    return 0


def told(diagnosis: Diagnosis) -> tuple[dict[str, Any], list[str]]:
    """What ``--json`` writes of a diagnosis and what the terminal prints, from one story
    (``hil_plant.gap.story``) and one diagnosis.json: the same figures."""
    from hil_plant.gap.story import best_entry, story_lines, tell

    data = diagnosis.to_json()
    # the explanation the report tells (the entry that qualifies), not merely the first ranked
    explanation = best_entry(diagnosis) if diagnosis.verdict != "no_gap" else None
    story = tell(diagnosis)
    summary = {
        "verdict": data["verdict"],
        "effect": explanation.name if explanation is not None else None,
        "gap_before": data["gap_before"],
        "gap_after": dict(explanation.held_out.per_signal) if explanation is not None else None,
        "shrink_pct": explanation.shrink_pct if explanation is not None else None,
        "closed_excess_pct": explanation.closed_excess_pct if explanation is not None else None,
        "sizes": [
            {
                "name": z.name,
                "value": z.value,
                "ci": [z.low, z.high],
                "unit": z.unit,
                "identified": z.identified,
            }
            for z in story.sizes
        ],
        "likely": data["likely"],
    }
    lines = story_lines(story)
    return summary, [lines[0], *(f"  {line}" for line in lines[1:]), *_summary(data)]


def _summary(data: dict[str, Any]) -> list[str]:
    """The gap signal by signal, the re-fit's refusals and the ranking, after the story."""
    lines = []
    for s, v in data["gap_before"].items():
        refit = data["gap_nominal_refit"].get(s)
        lines.append(
            f"  {s}: gap {100 * (v or 0):.2f} % NRMSE, after nominal re-fit {100 * (refit or 0):.2f} % NRMSE"
        )
    refused = [p["name"] for p in data.get("refit", {}).get("params", []) if not p["kept"]]
    if refused:
        lines.append(
            f"  nominal re-fit refused for {', '.join(refused)}: it grew the held-out error beyond the noise"
        )
    for i, entry in enumerate(data["ranking"][:3], 1):
        gaps = ", ".join(f"{s} {100 * (v or 0):.2f} % NRMSE" for s, v in entry["gap_after"].items())
        # a JSON written before sizes were judged reads as sized; an explanation stands on the
        # held-out data, its interval's reach aside (``hil_plant.gap.rank``)
        sized = entry.get("size_beyond_null", True) or entry.get("qualifies") or entry.get("partly")
        null = "" if sized else "; no size beyond its null: the nominal re-fit's"
        lines.append(
            f"  {i}. {entry['effect']}: {gaps} (closes {entry['closed_excess_pct']:.1f} % of the excess "
            f"above the noise floor{null})"
        )
    if data["indistinguishable"]:
        lines.append("  indistinguishable: " + "; ".join(" / ".join(p) for p in data["indistinguishable"]))
    return lines
