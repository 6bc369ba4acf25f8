"""``hil-plant simulate``: a batch run, faster than real time, on the loop's model and solver."""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

import numpy as np

from hil_plant.config import PlantConfig, load_config, resolve_config, resolve_shipped_file
from hil_plant.csv_io import write_csv
from hil_plant.scenario import Scenario, apply_set_options, load_scenario
from hil_plant.solver import simulate
from hil_plant.solver.first_run import compile_with_notice
from hil_plant.subcommands.human import add_json_option, report, simulate_lines, simulate_warnings


def add_subparser(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "simulate",
        description="Run a plant config through a scenario and write one CSV row per frame.",
    )
    parser.add_argument("config", help="plant config YAML, or a rig's name for its shipped one")
    parser.add_argument("--scenario", help="scenario YAML: input waveforms, duration, parameter overrides")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="constant input (valve_current_mA=8) or parameter (params.J_kgm2=0.003); repeatable",
    )
    parser.add_argument("--duration", type=float, help="simulated seconds (overrides the scenario)")
    parser.add_argument("--out", required=True, help="CSV to write (time_s, commands, readings)")
    parser.add_argument(
        "--faults",
        metavar="F",
        help="fault script: run frame by frame with its sensor, actuator and plant faults "
        "(bus faults and bench triggers do not apply without a bus)",
    )
    add_json_option(parser)
    parser.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from hil_plant.errors import ConfigError

    config = load_config(resolve_config(args.config))
    model = config.model
    if args.duration is not None and not (np.isfinite(args.duration) and args.duration > 0):
        raise ConfigError("--duration", f"must be a positive number of seconds, got {args.duration}")
    if args.scenario is not None:
        # a shipped scenario or fault script by its name alone, from any folder
        args.scenario = str(resolve_shipped_file(args.scenario, "scenarios", "scenario"))
        scenario = load_scenario(args.scenario, model, args.duration)
        scenario_where = args.scenario
    else:
        scenario = Scenario(args.duration if args.duration is not None else 1.0)
        scenario_where = "scenario"
    scenario, set_params = apply_set_options(scenario, model, args.set)
    scenario_params = {k: v for k, v in scenario.params.items() if k not in set_params}
    if scenario_params:
        config = config.with_params(scenario_params, scenario_where)
    if set_params:
        config = config.with_params(set_params, "--set")
    inputs = scenario.input_matrix(model, config.solver.frame_s, config.initial_inputs)
    if args.faults is not None:
        args.faults = str(resolve_shipped_file(args.faults, "faults", "fault script"))
        return _run_with_faults(args, config, inputs)
    _compile(config, inputs, batch=True)
    started = time.perf_counter()
    result = simulate(
        model, config.params, inputs, frame_s=config.solver.frame_s, substeps=config.solver.substeps
    )
    wall_s = time.perf_counter() - started
    header, rows = result.table()
    if result.frames_done < inputs.shape[0]:
        rows = rows[: result.frames_done + 1]
    write_csv(args.out, header, rows)
    summary = {
        "plant": model.name,
        "frames": int(result.frames_done),
        "simulated_s": round(result.frames_done * config.solver.frame_s, 6),
        "wall_s": round(wall_s, 3),
        "refined_frames": result.refined_frames,
        "out": str(args.out),
    }
    if result.frames_done < inputs.shape[0]:
        sys.stderr.write(
            "error: simulation: state became non-finite at "
            f"t = {result.frames_done * config.solver.frame_s:.4f} s;"
            f" rows up to there written to {args.out}\n"
        )
        report(args, summary, simulate_lines, simulate_warnings)
        return 1
    report(args, summary, simulate_lines, simulate_warnings)
    return 0


def _compile(config: PlantConfig, inputs: np.ndarray, batch: bool) -> None:
    """Compile (first run) or load the model once the input is known good, before the clock starts,
    so that wall_s is the run's alone; with ``batch`` the batch loop too, by a one-frame run."""
    model, frame_s, substeps = config.model, config.solver.frame_s, config.solver.substeps

    def warm_batch() -> object:
        return simulate(model, config.params, inputs[:1], frame_s=frame_s, substeps=substeps)

    compile_with_notice(model, _say, warm_batch if batch else None)


def _say(line: str) -> None:
    sys.stderr.write(line + "\n")
    sys.stderr.flush()


def _run_with_faults(args: argparse.Namespace, config: PlantConfig, inputs: np.ndarray) -> int:
    """``--faults F``: the scenario frame by frame with the script's hooks (hil_plant.faults.batch)."""
    from hil_plant.faults import load_fault_script
    from hil_plant.faults.batch import pad_effect_inputs, simulate_with_faults

    injector = load_fault_script(args.faults, config)
    # an ``effect`` entry attaches its effect to the rig's equations: the run uses that model, and
    # any input the effect adds (a logged reference) stays at its default
    config = injector.config
    inputs = pad_effect_inputs(config, inputs)
    _compile(config, inputs, batch=False)  # frame by frame: the batch loop is not used
    for entry, reason in injector.script.not_applicable_without_bus():
        sys.stderr.write(f"warning: {args.faults}: {entry.label}: not applicable in simulate: {reason}\n")
    started = time.perf_counter()
    result = simulate_with_faults(config, inputs, injector)
    wall_s = time.perf_counter() - started
    write_csv(args.out, result.header, result.rows)
    frame_s = config.solver.frame_s
    summary: dict[str, Any] = {
        "plant": config.rig.name,
        "frames": int(result.frames_done),
        "simulated_s": round(result.frames_done * frame_s, 6),
        "wall_s": round(wall_s, 3),
        "refined_frames": result.refined_frames,
        "out": str(args.out),
        "faults": {
            "script": str(args.faults),
            "not_applicable": result.not_applicable,
            "errors": injector.errors,
            "non_finite_commands": result.non_finite_commands,
            "events": injector.events(),
        },
    }
    if not result.complete:
        sys.stderr.write(
            "error: simulation: state became non-finite at "
            f"t = {result.frames_done * frame_s:.4f} s;"
            f" rows up to there written to {args.out}\n"
        )
        report(args, summary, simulate_lines, simulate_warnings)
        return 1
    report(args, summary, simulate_lines, simulate_warnings)
    return 0
