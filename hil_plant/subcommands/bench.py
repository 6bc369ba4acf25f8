"""``hil-plant bench KIND``: benchmark figures, printed as JSON on the last line.

Each kind is a row of ``BENCHMARKS``: the module and the function ``run(args) -> dict`` that
measures it, imported only when that kind runs (a kind whose module is not in this build says so
and exits 2), so ``hil-plant --help`` never pays for numpy or numba. A timed kind (``timed``: one
that measures for a while) takes ``--duration S`` and ``--realtime``; a kind with options of its own
names a function here that adds them (``arguments``), so that building the parser imports nothing
heavy. ``gap`` is not timed: it runs a fixed set of generated cases, and takes ``--cases``,
``--seed``, ``--workers``, ``--scheduler`` (its cases as tasks on a Dask cluster) and ``--json FILE``
instead; ``campaign-overhead`` takes ``--points``, ``--workers`` and ``--scheduler``.

====== ========================= =====================================================================
kind   module                    measures
====== ========================= =====================================================================
loop   hil_plant.bench.loop      the plant loop against an empty deadline loop, 1 and 2 kHz
solver hil_plant.bench.solver    the solver's cost per frame and accuracy
gap    hil_plant.bench.gap       the blind sim-to-real gap benchmark
campaign-overhead                the campaign engine's cost per point (hil_plant.bench.campaign_overhead)
startup hil_plant.bench.startup  ``hil-plant --help`` against the parser with every command imported
fuzz   hil_plant.bench.fuzz      generated frames through the plant's receive path, each counted once
====== ========================= =====================================================================
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import json
import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from hil_plant.errors import ConfigError


def _loop_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--rates", default="1000,2000", help="loop rates in Hz, comma-separated (default: 1000,2000)"
    )
    parser.add_argument(
        "--spin-us",
        type=float,
        default=0.0,
        help="busy-wait the last microseconds before each deadline, in both loops (default 0)",
    )


def _gap_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--family",
        default="all",
        help="the case family: hst (the rig settled), hst_starts (from rest or mid-motion), "
        "hst_model_form (a model-form difference beside an effect), cylinder, hst_forms (effects "
        "in their other physical families), cylinder_forms (the same on the cylinder), hst_laws and "
        "cylinder_laws (each effect in further laws, drawn per case); default all, each scored on its "
        "own too",
    )
    parser.add_argument(
        "--cases", type=int, help="run about this many of the default cases, spread evenly (default: all)"
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the case set (default 0)")
    parser.add_argument("--workers", type=int, default=2, help="cases run at once, processes (default 2)")
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run the cases as tasks on the Dask cluster at ADDRESS (tcp://host:8786) instead of a fork pool",
    )
    parser.add_argument(
        "--json", metavar="FILE", help="also write the summary and every case's result to FILE as JSON"
    )
    parser.add_argument(
        "--out",
        metavar="DIR",
        help="keep each finished case's result in DIR; the same command resumes there, running only "
        "the cases not yet finished (the whole benchmark takes hours)",
    )


def _overhead_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--points", type=int, default=1000, help="empty points to time (default 1000)")
    parser.add_argument(
        "--workers", type=int, default=2, help="processes of the embedded cluster (default 2)"
    )
    parser.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler instead")


def _fuzz_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--frames", type=int, default=100_000, help="frames to send (default 100000)")
    parser.add_argument("--plant", default="hst", help="the plant whose receive path is fuzzed (default hst)")
    parser.add_argument("--seed", type=int, default=1, help="seed of the frames (default 1)")
    parser.add_argument(
        "--replay", type=int, metavar="K", help="rebuild the run up to frame K and say what became of frame K"
    )


def _startup_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--repeats", type=int, default=7, help="interpreters started per figure (default 7)")


@dataclass(frozen=True)
class Benchmark:
    """One kind of ``hil-plant bench``: where its measuring function lives."""

    module: str
    function: str
    help: str
    arguments: Callable[[argparse.ArgumentParser], None] | None = None
    timed: bool = True  # takes --duration and --realtime


BENCHMARKS: dict[str, Benchmark] = {
    "loop": Benchmark(
        "hil_plant.bench.loop",
        "run_loop_bench",
        "plant loop (hst, virtual bus, reference controller) vs an empty deadline loop at 1 and 2 kHz",
        _loop_arguments,
    ),
    "solver": Benchmark("hil_plant.bench.solver", "run_solver_bench", "solver cost per frame and accuracy"),
    "gap": Benchmark(
        "hil_plant.bench.gap", "run_gap_bench", "blind sim-to-real gap benchmark", _gap_arguments, timed=False
    ),
    "startup": Benchmark(
        "hil_plant.bench.startup",
        "run_startup_bench",
        "hil-plant --help from a fresh interpreter, against the parser with every command imported",
        _startup_arguments,
        timed=False,
    ),
    "fuzz": Benchmark(
        "hil_plant.bench.fuzz",
        "run_fuzz_bench",
        "generated and mutated frames through the plant's receive path, each counted exactly once",
        _fuzz_arguments,
        timed=False,
    ),
    "campaign-overhead": Benchmark(
        "hil_plant.bench.campaign_overhead",
        "run_overhead_bench",
        "the campaign engine's (Dask's) cost per point, on empty points",
        _overhead_arguments,
        timed=False,
    ),
}


def _module_present(name: str) -> bool:
    try:
        return importlib.util.find_spec(name) is not None
    except ModuleNotFoundError:
        return False


def add_subparser(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "bench",
        description="Run one benchmark; the last line printed is its JSON result.",
    )
    kinds = parser.add_subparsers(dest="bench_kind", metavar="KIND", parser_class=type(parser))
    kinds.required = True
    for kind, benchmark in BENCHMARKS.items():
        kind_parser = kinds.add_parser(kind, help=benchmark.help, description=benchmark.help)
        if benchmark.timed:
            kind_parser.add_argument(
                "--duration", type=float, help="seconds per measurement (kind's default)"
            )
            kind_parser.add_argument(
                "--realtime", action="store_true", help="SCHED_FIFO, mlockall, gc off, 1 ns timer slack"
            )
        if benchmark.arguments is not None:
            benchmark.arguments(kind_parser)
        kind_parser.set_defaults(func=run_benchmark)


def run_benchmark(args: argparse.Namespace) -> int:
    kind: str = args.bench_kind
    benchmark = BENCHMARKS[kind]
    duration = getattr(args, "duration", None)
    if duration is not None and not duration > 0:
        raise ConfigError("--duration", f"must be > 0 seconds, got {duration:g}")
    if not _module_present(benchmark.module):
        raise ConfigError(f"bench {kind}", f"needs {benchmark.module}, which this build does not have yet")
    module = importlib.import_module(benchmark.module)
    function: Callable[[argparse.Namespace], dict[str, Any]] | None = getattr(
        module, benchmark.function, None
    )
    if function is None:
        raise ConfigError(f"bench {kind}", f"{benchmark.module} has no {benchmark.function}()")
    result = function(args)
    sys.stdout.write(json.dumps(result) + "\n")
    sys.stdout.flush()
    return 0
