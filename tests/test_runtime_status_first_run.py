"""The status line's fields carry names, units and the setpoint; the first run of a plant says that
numba compiles it and where its cache lives, and only when it does."""

from __future__ import annotations

import io
import re
import subprocess
import sys
from pathlib import Path

import pytest

from hil_plant.bus.open_bus import BusConfig, open_bus
from hil_plant.config import load_config, resolve_config
from hil_plant.controllers import ReferenceController
from hil_plant.rigs import get_rig
from hil_plant.rigs.spec import StatusField
from hil_plant.runtime.clock import SimulatedClock
from hil_plant.runtime.loop import PlantLoop
from hil_plant.runtime.rig import VirtualRig
from hil_plant.runtime.settings import LoopSettings
from hil_plant.runtime.status import format_fields
from hil_plant.solver.first_run import cache_dir, compile_with_notice

ROOT = Path(__file__).resolve().parents[1]


def test_format_fields_with_units_and_setpoint() -> None:
    fields = (StatusField("speed_rad_s", "speed", "rad/s"), StatusField("p_a_bar", "p_a", "bar", 1))
    text = format_fields(fields, {"speed_rad_s": 49.994, "p_a_bar": 58.44}, {"speed_rad_s": 50.0})
    assert text == "speed 49.99 rad/s (set 50.00) | p_a 58.4 bar"
    assert format_fields(fields, {"p_a_bar": 1.0}, {}) == "p_a 1.0 bar"


@pytest.mark.parametrize(("plant", "setpoint"), [("hst", 50.0), ("cylinder", 120.0)])
def test_the_loops_status_line(plant: str, setpoint: float) -> None:
    # the loop as hil-plant run builds it: the reference controller is one of its peers
    config = load_config(resolve_config(plant))
    settings = LoopSettings.from_config(config)
    bus_config = BusConfig("virtual", f"hil_plant_status_{plant}")
    plant_bus, controller_bus = open_bus(bus_config), open_bus(bus_config)
    try:
        controller = ReferenceController(plant, controller_bus, signal_map=settings.signal_map)
        loop = PlantLoop(config, plant_bus, SimulatedClock(), settings=settings, peers=[controller])
        loop.run(duration_s=0.2)
        text = loop.status_text()
        loop.close()
    finally:
        plant_bus.shutdown()
        controller_bus.shutdown()
    fields = get_rig(plant).status_fields
    first = fields[0]
    assert re.search(rf"\| {first.label} -?\d+\.\d\d {re.escape(first.unit)} \(set {setpoint:.2f}\)", text), (
        text
    )
    for field in fields[1:]:
        assert re.search(rf"\| {field.label} -?\d+\.\d+ {re.escape(field.unit)}( \||$)", text), text
    assert text.startswith("t     0.20 s | ")


def test_no_compile_notice_when_the_plant_is_loaded() -> None:
    config = load_config(resolve_config("hst"))
    with VirtualRig(config) as rig:  # compiled or loaded in this process now
        rig.run(0.001)
    said: list[str] = []
    assert compile_with_notice(config.model, said.append) == 0.0
    assert said == []


@pytest.mark.slow
def test_first_run_says_it_compiles_and_where_the_cache_is(tmp_path: Path) -> None:
    # A fresh cache folder: the compile really happens (tens of seconds on a busy machine).
    cache = tmp_path / "numba_cache"
    code = (
        "import sys; from hil_plant.config import load_config, resolve_config;"
        "from hil_plant.solver.first_run import compile_with_notice, cache_dir;"
        "said = [];"
        "compile_with_notice(load_config(resolve_config('cylinder')).model, said.append);"
        "print('\\n'.join(said))"
    )
    env = {"NUMBA_CACHE_DIR": str(cache), "PATH": "/usr/bin:/bin"}
    first = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    lines = first.stdout.splitlines()
    assert lines[0].startswith("compiling the cylinder model with numba: first run only")
    assert f"(cache: {cache}; NUMBA_CACHE_DIR moves it)" in lines[0]
    assert re.fullmatch(
        r"compiled the cylinder model in \d+\.\d s; later runs load it from the cache", lines[1]
    )
    again = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert again.stdout.strip() == ""


def test_cache_dir_default_is_beside_the_solver(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    assert cache_dir() == ROOT / "hil_plant" / "solver" / "__pycache__"
    monkeypatch.setenv("NUMBA_CACHE_DIR", "/somewhere")
    assert cache_dir() == Path("/somewhere")


def test_run_on_a_terminal_says_it_is_starting(monkeypatch: pytest.MonkeyPatch) -> None:
    from hil_plant.cli import main

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    terminal = Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    monkeypatch.setattr(sys, "stdout", io.StringIO())
    assert main(["run", "--channel", "hil_plant_status_start", "--simulated-time", "--duration", "0.05"]) == 0
    first_line = terminal.getvalue().splitlines()[0]
    assert first_line == (
        "starting hst at 1000 Hz on virtual hil_plant_status_start, the in-process controller, for 0.05 s"
    )
