"""The README's examples run as written: its pytest example through the ``hil`` plugin, and its
external controller (the controller protocol over python-can) closing the loop on the plant."""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path
from types import ModuleType

import pytest

from hil_plant.acceptance.session import HilSession

pytest_plugins = ["pytester"]

README = Path(__file__).resolve().parents[1] / "README.md"
MARKER = "<!-- tests/test_readme_examples.py runs this block"


def readme_blocks() -> list[str]:
    """The fenced Python blocks the README marks as run here, in order."""
    text = README.read_text(encoding="utf-8")
    pattern = re.escape(MARKER) + r"[^\n]*-->\n```python\n(.*?)\n```"
    return re.findall(pattern, text, flags=re.DOTALL)


def test_the_readme_marks_its_two_examples() -> None:
    blocks = readme_blocks()
    assert len(blocks) == 2
    assert blocks[0].startswith("def test_speed_step(hil):") and len(blocks[0].splitlines()) == 5
    assert "class SpeedPI:" in blocks[1]


def test_the_pytest_example_passes(pytester: pytest.Pytester) -> None:
    pytester.makepyfile(test_speed=readme_blocks()[0])
    # a process of its own, as `pytest test_speed.py` runs it (and no module state shared with this one)
    result = pytester.runpytest_subprocess("-q", "-p", "no:cacheprovider")
    result.assert_outcomes(passed=1)


def _load_controller(tmp_path: Path) -> ModuleType:
    path = tmp_path / "speed_pi.py"
    path.write_text(readme_blocks()[1] + "\n", encoding="utf-8")
    spec = importlib.util.spec_from_file_location("speed_pi", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["speed_pi"] = module
    try:
        spec.loader.exec_module(module)
    finally:
        del sys.modules["speed_pi"]
    return module


def test_the_external_controller_closes_the_loop(tmp_path: Path) -> None:
    speed_pi = _load_controller(tmp_path)
    with HilSession("hst", controller=speed_pi.SpeedPI) as hil:
        hil.setpoint(speed_rad_s=50).run(2.0)
        m = hil.metrics("speed_rad_s")
        hil.setpoint(speed_rad_s=60).run(1.5)
        trace = hil.trace
        summary = hil.close()
    # the setpoint reached it over the bus, and it holds the speed there
    assert m.target == 50.0 and abs(m.steady_state_error) < 0.2
    assert m.settling_time_s < 1.0
    assert float(trace["speed_rad_s"][-1]) == pytest.approx(60.0, abs=0.3)
    # every command it sent passed the plant's CRC and alive-counter checks
    codec = summary["bus"]["codec"]
    assert codec["accepted"] > 3000 and codec["rejected"] == 0
    assert summary["supervision"]["rx_timeouts"] == 0
