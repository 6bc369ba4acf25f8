"""A rig from another package (examples/rotary_rig), installed with pip, found through the entry
point ``hil_plant.rigs`` and used by every command, with no edit inside hil_plant.

The example is built as a wheel offline (``pip wheel --no-deps --no-build-isolation``, as
tests/test_packaging.py builds hil_plant's) and installed into a fresh venv that sees this
checkout's hil_plant and this venv's packages through a .pth file: the test leaves this venv as it
found it. Then ``hil-plant`` of that venv (``python -m hil_plant.cli``) lists the rig, simulates
it, runs it on the virtual bus against the reference controller, accepts its plan, diagnoses a log
it simulated and lists its DBC. The package brings an effect of its own (``rotary_rig.vane_leakage``,
through the entry point ``hil_plant.effects``): the rig lists it, and a fault script switches it on.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from test_packaging import _build_tool_missing, _env, _run, offline_wheel, venv_with_wheel

from hil_plant.effects import get_effect
from hil_plant.gap.effects import EFFECT_IDS, OUTPUT_EFFECTS

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "examples" / "rotary_rig"

_missing = _build_tool_missing()
# in CI a missing build tool fails the test instead (the fixture's build does)
pytestmark = pytest.mark.skipif(_missing is not None and os.environ.get("CI") != "true", reason=str(_missing))


class Venv:
    """A fresh venv with the example rig installed; ``hil_plant(...)`` runs its ``hil-plant``."""

    def __init__(self, root: Path, env: dict[str, str]) -> None:
        self.root = root
        self.python = root / "bin" / "python"
        self.env = env
        where = _run([self.python, "-c", "import rotary_rig; print(rotary_rig.HERE)"], root, env)
        assert where.returncode == 0, where.stderr
        # the folder of the installed package: its config, DBC, plan and scenario
        self.package = Path(where.stdout.strip())

    def hil_plant(self, *args: str | Path, cwd: Path) -> subprocess.CompletedProcess[str]:
        return _run([self.python, "-m", "hil_plant.cli", *args], cwd, self.env)

    def ok(self, *args: str | Path, cwd: Path) -> str:
        done = self.hil_plant(*args, cwd=cwd)
        assert done.returncode == 0, done.stdout + done.stderr
        assert "Traceback" not in done.stderr
        return done.stdout


@pytest.fixture(scope="module")
def venv(tmp_path_factory: pytest.TempPathFactory) -> Venv:
    tmp = tmp_path_factory.mktemp("external_rig")
    env = _env(tmp)
    src = tmp / "src"
    shutil.copytree(EXAMPLE, src, ignore=shutil.ignore_patterns("__pycache__", "*.egg-info", "build"))
    wheel = offline_wheel(src, tmp, env, "rotary_rig-*.whl")
    root = tmp / "venv"
    # this checkout's hil_plant (an editable install's own .pth is not run from a .pth line) and
    # this venv's packages
    venv_with_wheel(root, wheel, tmp, env, extra_paths=(str(ROOT),))
    return Venv(root, env)


def rig_info(venv: Venv, tmp_path: Path) -> dict:
    data = json.loads(venv.ok("rigs", "--json", cwd=tmp_path))
    (info,) = [rig for rig in data["rigs"] if rig["name"] == "rotary"]
    return info


def columns(path: Path) -> dict[str, np.ndarray]:
    with open(path, encoding="utf-8", newline="") as handle:
        rows = list(csv.reader(handle))
    body = np.array(rows[1:], dtype=float)
    return {name: body[:, i] for i, name in enumerate(rows[0])}


def test_the_installed_rig_is_listed_with_its_inputs_readings_and_commands(
    venv: Venv, tmp_path: Path
) -> None:
    info = rig_info(venv, tmp_path)
    assert info["origin"] == "rotary_rig"
    assert venv.package.is_relative_to(venv.root)  # the installed copy, not the example's source
    assert info["inputs"] == ["valve_cmd_pct"]
    assert info["readings"] == ["angle_deg", "speed_deg_s", "p_a_bar", "p_b_bar", "spool_pos_pct"]
    assert info["bus"] and info["diagnosis"]
    # the library's effect and the package's own, each with the parameters a fault script may set
    assert info["effects"] == {
        "valve_dynamics": ["gap_spool_lag_ratio"],
        "vane_leakage": ["gap_vane_gap_growth_1_Pa"],
    }
    assert Path(info["dbc"]).name == "rotary_rig.dbc" and Path(info["dbc"]).is_relative_to(venv.root)
    text = venv.ok("rigs", cwd=tmp_path)
    assert "rotary  (rotary_rig)" in text and "commands  simulate, run, accept, diagnose" in text
    # its own DBC, with the canonical names of its map
    listing = json.loads(venv.ok("dbc", "--plant", "rotary", "--json", cwd=tmp_path))
    assert Path(listing["dbc"]).name == "rotary_rig.dbc"
    canonical = {s["name"]: s["canonical_name"] for m in listing["messages"] for s in m["signals"]}
    assert canonical["SpoolCmd"] == "valve_cmd_pct" and canonical["State"] == "plant_state"


def test_simulate_run_accept_and_diagnose_the_installed_rig(venv: Venv, tmp_path: Path) -> None:
    # simulate: the open-loop scenario of the package
    run_csv = tmp_path / "rotary_run.csv"
    scenario = venv.package / "valve_multisine.yaml"
    venv.ok("simulate", "rotary", "--scenario", scenario, "--out", run_csv, cwd=tmp_path)
    data = columns(run_csv)
    assert len(data["time_s"]) == 3001
    assert np.ptp(data["angle_deg"]) > 10.0  # the shaft swings against the spring
    assert np.all(np.abs(data["p_a_bar"] + data["p_b_bar"] - 100.0) < 25.0)  # about the null pressure

    # the package's own effect, switched on by a fault script at 1 s: the vane leaks more as the
    # pressure across it rises, so the chambers hold a smaller difference against the spring
    faults = tmp_path / "vane_wear.yaml"
    entry = {
        "kind": "effect",
        "target": "vane_leakage",
        "set": {"gap_vane_gap_growth_1_Pa": 2e-7},
        "at_s": 1.0,
    }
    faults.write_text(json.dumps({"faults": [entry]}))  # JSON is YAML
    worn_csv = tmp_path / "rotary_worn.csv"
    venv.ok("simulate", "rotary", "--scenario", scenario, "--faults", faults, "--out", worn_csv, cwd=tmp_path)
    worn = columns(worn_csv)
    np.testing.assert_array_equal(worn["angle_deg"][:1000], data["angle_deg"][:1000])
    # at 2e-7 /Pa the leakage at the 7 bar the swing holds is half as much again as the nominal law
    held_bar = np.mean(np.abs(data["p_a_bar"] - data["p_b_bar"])[1500:])
    assert np.mean(np.abs(worn["p_a_bar"] - worn["p_b_bar"])[1500:]) < 0.95 * held_bar

    # run: the reference angle loop over the rig's own DBC on the virtual bus, in simulated time
    log = tmp_path / "log"
    venv.ok(
        "run",
        "rotary",
        "--simulated-time",
        "--duration",
        "0.5",
        "--setpoint",
        "20",
        "--log",
        log,
        cwd=tmp_path,
    )
    summary = json.loads((log / "summary.json").read_text())
    assert summary["plant"] == "rotary" and summary["bus"]["supervised_messages"] == ["RotValveCmd"]
    assert summary["supervision"]["rx_timeouts"] == 0 and summary["bus"]["codec"]["rejected"] == 0
    angle = columns(log / "signals.csv")["angle_deg"]
    assert angle[0] == pytest.approx(0.0, abs=1e-6) and angle[-1] == pytest.approx(20.0, abs=0.2)

    # accept: the package's plan, by the rig's name
    report = tmp_path / "report"
    plan = venv.package / "angle_steps.yaml"
    venv.ok(
        "accept", plan, "--controller", "reference", "--quiet", "--no-plots", "--report", report, cwd=tmp_path
    )
    results = json.loads((report / "results.json").read_text())
    assert results["plant"] == "rotary" and results["criteria_failed"] == 0
    assert results["criteria_total"] >= 10

    # diagnose: the simulated log is the model itself, so no gap
    diagnosis = tmp_path / "diagnosis"
    venv.ok("diagnose", "rotary", "--measured", run_csv, "--quiet", "--report", diagnosis, cwd=tmp_path)
    found = json.loads((diagnosis / "diagnosis.json").read_text())
    assert found["verdict"] == "no_gap"
    # the effects of the library it does not attach are listed though the rig names only some, with
    # the reason it gives (rotary_rig/gap.py: through hil_plant.gap.plants.library_plant)
    not_applicable = found["not_applicable"]
    assert not_applicable["piston_ripple"] == "a vane actuator, no pistons"
    assert not_applicable["bulk_modulus"] == "not attached to this rig"
    # the suspects of the library: neither a readings effect nor a rig element (cross_port_relief)
    library = {e for e in EFFECT_IDS if e not in OUTPUT_EFFECTS and get_effect(e).suspect}
    assert set(not_applicable) == library - {"valve_dynamics"}
