"""``hil-plant campaign SPEC.yaml --out DIR``: many independent points of a rig, on Dask.

::

    hil-plant campaign configs/campaigns/hst_tolerance_mc.yaml --out mc            # this machine's cores
    hil-plant campaign SPEC --workers 2 --limit 10 --out quick                      # the first 10 points
    hil-plant campaign SPEC --scheduler tcp://head:8786 --out mc                    # an existing cluster

Without ``--scheduler`` an embedded LocalCluster runs ``--workers`` processes (default: the cores).
Each finished point is written to ``DIR`` at once; a run with the same ``DIR`` resumes and runs
only the points not there (``DIR`` from another spec is refused). It prints a one-screen summary
(``--json``: one JSON line) and writes ``DIR/results.parquet`` (``results.csv`` without pyarrow)
and ``DIR/report.html``. Exit status 0: every point finished and passed; 1: some failed or were
lost; 2: a bad spec or bad arguments; 130: stopped by Ctrl-C (what finished is kept, with its table
and report, and the same command resumes).
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from hil_plant.subcommands.human import add_json_option, report


def add_subparser(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "campaign",
        description=(
            "Run a campaign spec (configs/campaigns/*.yaml): acceptance plans, simulations or "
            "diagnoses over parameter grids, Latin-hypercube or Monte Carlo draws, fault scripts and "
            "controllers, each point a task on a Dask cluster (embedded, or --scheduler)."
        ),
    )
    parser.add_argument(
        "spec", help="campaign spec YAML, or a shipped spec's name (hst_tolerance_mc: configs/campaigns/...)"
    )
    parser.add_argument("--out", required=True, metavar="DIR", help="results, report and finished points")
    parser.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, tcp://host:8786")
    parser.add_argument("--workers", type=int, help="processes of the embedded cluster (default: the cores)")
    parser.add_argument("--limit", type=int, metavar="N", help="run only the first N points")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    add_json_option(parser)
    parser.set_defaults(func=campaign_command)


def _lines(summary: dict[str, Any]) -> list[str]:
    rate = summary["pass_rate"]
    shown = f"{100 * rate:.1f} %" if rate is not None else "-"
    workers = summary["workers"]
    lines = [
        f"{summary['campaign']}: {summary['passed']} of {summary['finished']} points passed ({shown}); "
        f"{summary['points_total']} in the spec, {summary['ran']} run now, {summary['resumed']} resumed, "
        f"{summary['errors']} errors, {len(summary['lost'])} lost",
        f"  wall {summary['wall_s']:.1f} s on {workers} worker{'' if workers == 1 else 's'} "
        f"({summary['scheduler']})",
    ]
    failing = [w for w in summary["worst"] if not w["passed"]]
    if failing:
        lines.append("  worst points:")
        for w in failing:
            ratio = w["worst_ratio"]
            why = w["error"] or "; ".join(w["failures"]) or "-"
            inputs = ", ".join(
                f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}" for k, v in w["inputs"].items()
            )
            lines.append(f"    {w['id']}  {inputs}")
            lines.append(
                f"      worst {w['worst_criterion']} at {ratio:.3g} x its limit: {why}"
                if ratio is not None
                else f"      {why}"
            )
    for item in summary["lost"]:
        lines.append(f"  lost: {item}")
    lines.append(f"  results: {summary['results']}")
    lines.append(f"  report: {summary['report']}")
    return lines


def campaign_command(args: argparse.Namespace) -> int:
    from hil_plant.campaign.engine import MISSING, engine_available
    from hil_plant.campaign.run import run_campaign
    from hil_plant.campaign.spec import load_spec
    from hil_plant.config import resolve_shipped_file
    from hil_plant.errors import ConfigError
    from hil_plant.progress import ProgressBar

    spec = load_spec(resolve_shipped_file(args.spec, "campaigns", "campaign spec"))
    if not engine_available():
        raise ConfigError("campaign", MISSING)
    progress = None if args.quiet else ProgressBar(sys.stderr, 1, every_step=False)
    try:
        summary = run_campaign(spec, args.out, args.scheduler, args.workers, args.limit, progress)
    except KeyboardInterrupt:
        from pathlib import Path

        from hil_plant.campaign.store import CAMPAIGN_JSON, CampaignStore

        # stopped before the folder was made: nothing to count, and no folder to make now
        started = (Path(args.out) / CAMPAIGN_JSON).is_file()
        kept = len(CampaignStore(args.out, spec).finished()) if started else 0
        sys.stderr.write(
            f"\ncampaign stopped: {kept} finished points are kept in {args.out}, with its results and "
            "report of them; the same command resumes\n"
        )
        return 130
    report(args, summary, _lines)
    complete = summary["finished"] >= summary["points_wanted"] and not summary["lost"]
    return 0 if complete and summary["failed"] == 0 else 1
