"""``hil-plant dbc``: the listing, the bus load figures, JSON, and errors with exit status 2."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from hil_plant.bus.dbc import load_dbc
from hil_plant.cli import main

FILES = Path(__file__).parent / "files"
MESSAGE_NAMES = [m.name for m in load_dbc().messages]


def test_listing_names_every_message_and_canonical_signal(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["dbc"]) == 0
    out = capsys.readouterr().out
    for name in MESSAGE_NAMES:
        assert re.search(rf"^0x[0-9A-F]{{3}} {name} ", out, re.MULTILINE), name
    for canonical in ("valve_current_mA", "p_a_bar", "load_resistance_Nsm5", "angle_rad"):
        assert canonical in out
    assert "cycle 1 ms" in out and "cycle event" in out


def test_bus_load_500k_names_every_message_and_a_load_figure(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["dbc", "--bus-load", "500000"]) == 0
    out = capsys.readouterr().out
    load_part = out.split("bus load", 1)[1]
    for name in MESSAGE_NAMES:
        assert name in load_part, name
    totals = [float(x) for x in re.findall(r"^  total .* (\d+\.\d+) %$", out, re.MULTILINE)]
    assert len(totals) == 3  # hst, cylinder and mts_press
    assert all(0 < total <= 60.0 for total in totals)
    assert "worst-case bit stuffing" in out


def test_bus_load_for_one_plant_as_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["dbc", "--bus-load", "500000", "--plant", "cylinder", "--json"]) == 0
    document = json.loads(capsys.readouterr().out)
    names = {m["name"] for m in document["messages"]}
    assert "CylValveCmd" in names and "HstValveCmd" not in names
    (load,) = document["bus_load"]
    assert load["plant"] == "cylinder"
    assert load["load_pct"] <= 60.0
    assert sum(m["bits_per_s"] for m in load["messages"]) == pytest.approx(load["bits_per_s"])
    valve = next(m for m in document["messages"] if m["name"] == "CylValveCmd")
    spool = next(s for s in valve["signals"] if s["name"] == "SpoolCmd")
    assert spool["canonical_name"] == "valve_cmd_pct"
    assert (spool["minimum"], spool["maximum"], spool["unit"]) == (-100, 100, "%")


def test_loop_rate_changes_the_plant_rates(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["dbc", "--bus-load", "500000", "--loop-rate-hz", "500", "--json"]) == 0
    document = json.loads(capsys.readouterr().out)
    hst = next(load for load in document["bus_load"] if load["plant"] == "hst")
    rates = {m["name"]: m["frames_per_s"] for m in hst["messages"]}
    assert rates["HstFeedbackFast"] == 500.0
    assert rates["HstValveCmd"] == 1000.0


@pytest.mark.parametrize("fixture", ["broken_signal_outside_frame.dbc", "broken_syntax.dbc"])
def test_broken_dbc_exits_2_with_the_file_named(capsys: pytest.CaptureFixture[str], fixture: str) -> None:
    path = FILES / fixture
    assert main(["dbc", "--dbc", str(path), "--bus-load", "500000"]) == 2
    captured = capsys.readouterr()
    assert captured.err.startswith(f"error: {path}: ")
    assert "Traceback" not in captured.err
    assert captured.out == ""


def test_missing_dbc_exits_2(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    path = tmp_path / "missing.dbc"
    assert main(["dbc", "--dbc", str(path)]) == 2
    assert capsys.readouterr().err == f"error: {path}: no such file\n"


@pytest.mark.parametrize(
    "argv",
    [
        ["dbc", "--plant", "pump"],
        ["dbc", "--bus-load", "0"],
        ["dbc", "--bus-load", "500000", "--loop-rate-hz", "-1"],
    ],
)
def test_bad_options_exit_2(capsys: pytest.CaptureFixture[str], argv: list[str]) -> None:
    assert main(argv) == 2
    assert capsys.readouterr().err.startswith("error: --")


def test_foreign_dbc_without_plant_attributes_gives_one_figure(
    capsys: pytest.CaptureFixture[str],
) -> None:
    path = FILES / "motorola_extended.dbc"
    assert main(["dbc", "--dbc", str(path), "--bus-load", "250000"]) == 0
    out = capsys.readouterr().out
    assert "bus load, all messages" in out
    assert "0x80000300" not in out  # extended IDs are shown in 8 hex digits
    assert "0x00000300 ValveCmdX" in out
