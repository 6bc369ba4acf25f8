"""``hil-plant accept`` in real time on a kernel SocketCAN ``vcan0`` against the reference
controller as a separate process (``tools/reference_controller.py``).

The plant loop and the test bench run in the ``hil-plant accept`` process, each on its own socket;
the controller only speaks the DBC: it takes its setpoint from the bench's HstSetpoint frames and
closes the loop with its valve command. What is checked is function: the plan runs to its end in
real time, the setpoints cross the bus to the controller and its commands to the plant, every
criterion gets a verdict, and the reports come out and validate. Inside the emulated VM Python is
several times slower, and on a busy host the controller process cannot keep its 1 ms cycle: the
plan's verdict is asserted only where it did (the test says how that is judged). Nothing
waits a fixed time: the controller is up before the plant starts (it idles until feedback
arrives), and ``accept`` ends by itself.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml

from .children import CHANNEL, REPO_ROOT, Child, child_env

pytestmark = pytest.mark.vcan

# Generous for an emulated guest (a cold numba cache means minutes); the plan is 65 s of wall time.
ACCEPT_TIMEOUT_S = 900.0
# Long steps and loose limits: in the emulated guest the controller process gets the CPU in bursts
# (it reads a few hundred of the plant's frames a second, tens of milliseconds late), so the loop
# is slow and rough; what is checked is that it gets there, not how fast.
PLAN: dict[str, Any] = {
    "name": "vcan_short",
    "description": "a speed step and a load step against an external controller on vcan0",
    "config": "hst",
    "initial": {"setpoint": 50.0, "load_resistance_Nsm5": 7.5e9},
    "settle_s": 20.0,
    "criteria": {"pressure_limit_bar": {"max": 150.0, "signals": ["p_motor_in_bar", "p_pump_bar"]}},
    "steps": [
        {
            "name": "speed step 50 -> 60 rad/s",
            "duration_s": 25.0,
            "setpoint": 60.0,
            "criteria": {
                "settling_time_s": {"max": 20.0, "band_pct": 20},
                "steady_state_error": {"max": 2.0, "window_s": 3.0},
            },
        },
        {
            "name": "Rpl step up 7.5e9 -> 2e10",
            "duration_s": 20.0,
            "load": {"load_resistance_Nsm5": 2.0e10},
            "criteria": {"steady_state_error": {"max": 2.0, "window_s": 3.0}},
        },
    ],
}


def test_accept_in_real_time_against_the_reference_controller_process(tmp_path: Path) -> None:
    # In the VM, tools/vcan_vm.py points NUMBA_CACHE_DIR at the plant models it compiled on the
    # host, and that wins (compiling them under emulation takes minutes per process).
    env = child_env(tmp_path / "numba_cache")
    env["PYTHONFAULTHANDLER"] = "1"
    plan = tmp_path / "vcan_short.yaml"
    plan.write_text(yaml.safe_dump(PLAN, sort_keys=False))
    report = tmp_path / "report"
    controller = Child(
        [sys.executable, str(REPO_ROOT / "tools" / "reference_controller.py"),
         "--plant", "hst", "--interface", "socketcan", "--channel", CHANNEL, "--setpoint", "50"],
        tmp_path, "controller", env,
    )  # fmt: skip
    try:
        accept = Child(
            [sys.executable, "-m", "hil_plant.cli", "accept", str(plan),
             "--interface", "socketcan", "--channel", CHANNEL,
             # the guest's scheduling stalls would trip the 3 ms default now and then
             "--rx-timeout-cycles", "300", "--report", str(report),
             "--no-plots"],  # the plots are checked on the host; drawing them in the guest is slow
            tmp_path, "accept", env,
        )  # fmt: skip
        try:
            accept.popen.wait(timeout=ACCEPT_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            # SIGABRT: faulthandler writes where every thread was to stderr before it ends.
            accept.stop(signal.SIGABRT)
            late = f"hil-plant accept did not end within {ACCEPT_TIMEOUT_S:.0f} s"
            pytest.fail(f"{late}; stderr:\n{accept.stderr[-3000:]}")
        accept.stop()
    finally:
        controller.stop()
    controller_text = controller.stdout
    accept_stdout = accept.stdout
    why = (
        f"accept exited {accept.popen.returncode}\n--- stdout\n{accept_stdout[-4000:]}\n--- stderr\n"
        f"{accept.stderr[-3000:]}\n--- controller\n{controller_text[-2000:]}{controller.stderr[-2000:]}"
    )
    # A verdict, not a crash: 0 (all passed) or 1 (some failed); 2 and 3 are a bad plan or bus.
    assert accept.popen.returncode in (0, 1), why
    assert accept_stdout.strip().splitlines()[-1].startswith("vcan_short: "), why
    results = json.loads((report / "results.json").read_text())
    assert results["mode"]["simulated_time"] is False
    assert results["mode"]["interface"] == "socketcan" and results["mode"]["channel"] == CHANNEL
    assert results["mode"]["controller"] == "external (on the bus)"
    assert results["criteria_total"] == 4
    # The controller's valve commands reached the plant's socket ...
    assert results["loop"]["bus"]["codec"]["accepted"] > 0, why
    # ... and the bench's setpoints reached the controller's: the last one it had was 60.
    summary = json.loads(controller_text.strip().splitlines()[-1])
    assert summary["setpoint_from_bus"] is True, why
    assert summary["setpoint"] == pytest.approx(60.0, abs=0.02)
    assert summary["frames_sent"] > 0
    for name in ("junit.xml", "report.md", "report.html", "trace.csv"):
        assert (report / name).stat().st_size > 0
    xmlschema = pytest.importorskip("xmlschema")
    xmlschema.XMLSchema(str(REPO_ROOT / "tests" / "files" / "junit_ant.xsd")).validate(
        str(report / "junit.xml")
    )
    # The verdict itself is a question of timing: an emulated guest on a busy host starves the
    # controller process (it then runs its 1 ms cycle late nearly every time, on feedback tens of
    # milliseconds old, and the loop does not settle). Where it kept its cycle, the plan must pass.
    scheduler = summary["scheduler"]
    if scheduler["overruns"] < 0.1 * scheduler["frames"]:
        assert accept.popen.returncode == 0, why
        assert results["verdict"] == "pass"
