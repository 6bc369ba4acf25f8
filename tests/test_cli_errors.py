"""Errors that say what to do: the closest key or name (difflib), the shipped configs, the same
answer from every command for a misspelt bus key, and a bus that will not open with its errno in
words and the ``ip link`` / ``modprobe vcan`` lines to try."""

from __future__ import annotations

import errno
import json
from pathlib import Path
from typing import Any

import can
import pytest
from test_faults_support import plant_config

from hil_plant.cli import main
from hil_plant.errors import ConfigError
from hil_plant.faults.script import FaultScript
from hil_plant.suggest import hint


def _error(argv: list[str], capsys: pytest.CaptureFixture[str], status: int = 2) -> str:
    assert main(argv) == status
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "Traceback" not in err
    return err


def test_hint_offers_the_closest_or_lists_all() -> None:
    assert hint("J_kgm", {"J_kgm2", "Dm_m3_rad", "Vm_m3"}) == "did you mean `J_kgm2`?"
    assert hint("colour", {"seed", "faults"}) == "allowed: faults, seed"


def test_unknown_param_gets_the_closest_name_not_the_list(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = tmp_path / "c.yaml"
    config.write_text("plant: hst\nparams:\n  J_kgm: 0.01\n")
    err = _error(["simulate", str(config), "--out", str(tmp_path / "x.csv")], capsys)
    assert err == f"error: {config}: params.J_kgm: unknown key (did you mean `J_kgm2`?)\n"


def test_unknown_config_name_lists_the_shipped_ones(capsys: pytest.CaptureFixture[str]) -> None:
    err = _error(["run", "hts", "--simulated-time", "--duration", "0.01"], capsys)
    assert err.startswith("error: hts: no such file, nor a shipped config (did you mean `hst`? ")
    assert "shipped: cylinder, hst, mts_press, or a file of " in err and "hst_dasgupta2006.yaml" in err


def test_a_misspelt_bus_key_is_refused_alike_by_every_command(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = tmp_path / "c.yaml"
    config.write_text("plant: hst\nbus:\n  rx_timout_cycles: 5\n")
    said = f"error: {config}: bus.rx_timout_cycles: unknown key (did you mean `rx_timeout_cycles`?)\n"
    assert _error(["simulate", str(config), "--out", str(tmp_path / "x.csv")], capsys) == said
    assert _error(["run", str(config), "--simulated-time", "--duration", "0.01"], capsys) == said
    config.write_text("plant: hst\nbus:\n  reconnect: {max_atempts: 3}\n")
    err = _error(["simulate", str(config), "--out", str(tmp_path / "x.csv")], capsys)
    assert "bus.reconnect.max_atempts: unknown key (did you mean `max_attempts`?)" in err


def test_a_fault_key_gets_the_closest_parameter() -> None:
    data = {"faults": [{"kind": "bias", "target": "speed_rad_s", "at_s": 0, "ofset": 1.0}]}
    with pytest.raises(ConfigError, match="ofset: unknown key for kind bias \\(did you mean `offset`\\?\\)"):
        FaultScript.from_data(data, plant_config("hst"), "f.yaml")


@pytest.mark.parametrize(
    ("number", "words", "cause"),
    [
        (errno.ENODEV, "No such device (ENODEV, errno 19)", "there is no interface of that name"),
        (errno.ENETDOWN, "Network is down (ENETDOWN, errno 100)", "the interface exists but is down"),
    ],
)
def test_a_socketcan_bus_that_will_not_open_says_what_to_try(
    number: int, words: str, cause: str, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def refuse(**kwargs: Any) -> can.BusABC:
        raise OSError(number, "from the kernel")

    monkeypatch.setattr(can, "Bus", refuse)
    err = _error(["run", "--interface", "socketcan", "--channel", "can9", "--duration", "0.1"], capsys, 3)
    first, *rest = err.splitlines()
    assert first == f"error: bus: cannot open socketcan bus on channel 'can9': {words}: {cause}"
    commands = [line.split("#")[0].strip() for line in rest]
    for line in (
        "ip link show",
        "sudo modprobe vcan",
        "sudo ip link add dev vcan0 type vcan",
        "sudo ip link set up vcan0",
    ):
        assert line in commands
    assert rest[-1] == "or, for a real adapter: sudo ip link set can9 up type can bitrate 500000"


def test_a_reader_that_goes_away_ends_the_listing_quietly() -> None:
    # ``hil-plant dbc | head -1`` once head has gone: every write meets a closed pipe, no traceback
    import os
    import subprocess
    import sys

    read_end, write_end = os.pipe()
    os.close(read_end)  # the reader is gone before the first line is written
    try:
        result = subprocess.run(
            [sys.executable, "-c", "from hil_plant.cli import main; raise SystemExit(main(['dbc']))"],
            stdout=write_end,
            stderr=subprocess.PIPE,
            timeout=60,
        )
    finally:
        os.close(write_end)
    stderr = result.stderr.decode()
    assert result.returncode == 141
    assert "Traceback" not in stderr and "BrokenPipe" not in stderr


def test_shipped_plans_and_campaign_specs_resolve_by_name_and_a_misspelt_one_gets_the_closest(
    capsys: pytest.CaptureFixture[str],
) -> None:
    from hil_plant.config import config_dir, resolve_shipped_file

    assert resolve_shipped_file("hst_speed", "acceptance", "acceptance plan") == (
        config_dir() / "acceptance" / "hst_speed.yaml"
    )
    assert resolve_shipped_file("hst_tolerance_mc", "campaigns", "campaign spec") == (
        config_dir() / "campaigns" / "hst_tolerance_mc.yaml"
    )
    err = _error(["accept", "hst_sped", "--controller", "reference"], capsys)
    assert err.startswith(
        "error: hst_sped: no such file, nor a shipped acceptance plan (did you mean `hst_speed`?"
    )
    err = _error(["campaign", "hst_tolerance", "--out", "unused"], capsys)
    assert "nor a shipped campaign spec (did you mean `hst_tolerance_mc`?" in err


def test_a_misspelt_yaml_path_gets_the_closest_file_beside_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from hil_plant.config import config_dir

    plan = config_dir() / "acceptance" / "hst_sped.yaml"
    err = _error(["accept", str(plan), "--controller", "reference"], capsys)
    assert err == f"error: {plan}: file not found (did you mean `{plan.parent / 'hst_speed.yaml'}`?)\n"
    scenario = config_dir() / "scenarios" / "hst_curent_step.yaml"
    err = _error(["simulate", "hst", "--scenario", str(scenario), "--out", str(tmp_path / "x.csv")], capsys)
    assert f"did you mean `{scenario.parent / 'hst_current_step.yaml'}`?" in err


def test_a_misspelt_controller_factory_gets_the_one_it_starts(capsys: pytest.CaptureFixture[str]) -> None:
    module = "hil_plant.acceptance.testing_controllers"
    err = _error(["accept", "hst_speed", "--controller", f"{module}:HighGain", "--no-plots"], capsys)
    assert err.endswith(f"{module} has no HighGain (did you mean `HighGainController`?)\n")
    err = _error(["accept", "hst_speed", "--controller", f"{module}:Nothing", "--no-plots"], capsys)
    assert "(it defines: HighGainController, IgnoresSafeStateController, NoAntiWindupController" in err


def test_shipped_scenarios_and_fault_scripts_resolve_by_name_from_any_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)  # not the repository's root: the names must not lean on it
    out = tmp_path / "x.csv"
    argv = ["simulate", "hst", "--scenario", "hst_current_step", "--faults", "hst_motor_leak", "--json"]
    assert main([*argv, "--duration", "1.2", "--out", str(out)]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["faults"]["script"].endswith("configs/faults/hst_motor_leak.yaml")
    assert [e["event"] for e in summary["faults"]["events"]][:1] == ["start"]
    err = _error(["simulate", "hst", "--scenario", "hst_curent_step", "--out", str(out)], capsys)
    assert "nor a shipped scenario (did you mean `hst_current_step`?" in err
