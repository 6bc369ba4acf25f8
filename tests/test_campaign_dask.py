"""Campaigns on Dask (hil_plant.campaign): the same points on any cluster, a lost worker, a resume.

Tiny points (0.2 s of hst around a valve-current step, a 6-point grid x Monte Carlo) keep it fast;
the serial run (``run_serial``, no engine) is the reference every cluster must match point for
point. The real-cluster tests start ``dask scheduler`` and two ``dask worker`` processes on
localhost (free ports, a scheduler file) and stop them at the end, on failure too. The worker that
the last test kills is one it started itself, while that worker has a point in hand.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml

pytest.importorskip("distributed")

from hil_plant.campaign.engine import Engine
from hil_plant.campaign.expand import expand
from hil_plant.campaign.run import run_campaign, run_serial
from hil_plant.campaign.spec import load_spec
from hil_plant.cli import main

#: bounded waits for processes to come up (a poll, not a sleep to let time pass)
READY_TIMEOUT_S = 90.0


def _spec(draws: int = 3) -> dict[str, Any]:
    return {
        "name": "tiny",
        "config": "hst",
        "seed": 11,
        "produce": "simulate",
        "simulate": {
            "scenario": "step.yaml",
            "duration_s": 0.2,
            "readings": ["speed_rad_s", "p_motor_in_bar"],
        },
        "axes": {
            "grid": {"J": {"values": [0.8, 1.2], "scales": "J_kgm2"}},
            "monte_carlo": {
                "draws": draws,
                "variables": {
                    "leakage": {
                        "distribution": "loguniform",
                        "low": 0.3,
                        "high": 3.0,
                        "divides": ["Rlkg_Nsm5", "Ripl_Nsm5"],
                    }
                },
            },
        },
    }


def _write_spec(folder: Path, data: dict[str, Any], name: str = "tiny.yaml") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "step.yaml").write_text(
        yaml.safe_dump(
            {
                "duration_s": 0.2,
                "inputs": {"valve_current_mA": {"kind": "step", "initial": 3.0, "final": 8.0, "at_s": 0.05}},
            }
        )
    )
    path = folder / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, dict[str, Any]]]:
    """The tiny spec and its serial results by point id."""
    path = _write_spec(tmp_path_factory.mktemp("spec"), _spec())
    spec = load_spec(path)
    return path, {r["id"]: r for r in run_serial(spec, expand(spec))}


def _same_as_serial(records: dict[str, dict[str, Any]], serial: dict[str, dict[str, Any]]) -> None:
    assert sorted(records) == sorted(serial)
    for point_id, record in records.items():
        expected = serial[point_id]
        assert record["inputs"] == expected["inputs"], point_id
        assert record["params"] == expected["params"], point_id
        assert record["passed"] == expected["passed"] is True, point_id
        assert record["outputs"] == expected["outputs"], point_id  # bit for bit


def _points(out: Path) -> dict[str, dict[str, Any]]:
    return {p.stem: json.loads(p.read_text()) for p in sorted((out / "points").glob("*.json"))}


def test_a_local_cluster_of_two_workers_gives_the_serial_results(
    tmp_path: Path, tiny: tuple[Path, dict[str, dict[str, Any]]]
) -> None:
    path, serial = tiny
    # the step moves the speed: points differ from each other, so a mix-up would show
    finals = {r["outputs"]["speed_rad_s.final"] for r in serial.values()}
    assert len(finals) == len(serial) == 6
    summary = run_campaign(load_spec(path), tmp_path / "out", workers=2)
    assert summary["workers"] == 2
    assert (summary["finished"], summary["ran"], summary["passed"], summary["lost"]) == (6, 6, 6, [])
    _same_as_serial(_points(tmp_path / "out"), serial)
    assert (tmp_path / "out" / "results.parquet").is_file()
    assert (tmp_path / "out" / "report.html").is_file()


class Cluster:
    """``dask scheduler`` and ``dask worker`` processes on localhost, stopped by ``stop``."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.processes: list[subprocess.Popen[bytes]] = []
        self.workers: dict[str, subprocess.Popen[bytes]] = {}
        scheduler_file = folder / "scheduler.json"
        self._start(
            [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", "0",
             "--no-dashboard", "--scheduler-file", str(scheduler_file)],
            "scheduler",
        )  # fmt: skip
        deadline = time.monotonic() + READY_TIMEOUT_S
        while not scheduler_file.is_file() or not scheduler_file.read_text().strip():
            if time.monotonic() > deadline or self.processes[0].poll() is not None:
                raise RuntimeError(f"the scheduler did not start: {self._log('scheduler')}")
            time.sleep(0.05)
        self.address: str = json.loads(scheduler_file.read_text())["address"]

    def _log(self, name: str) -> str:
        path = self.folder / f"{name}.log"
        return path.read_text()[-2000:] if path.is_file() else ""

    def _start(self, command: list[str], name: str) -> subprocess.Popen[bytes]:
        with (self.folder / f"{name}.log").open("wb") as log:  # the child holds its own copy
            process = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT)
        self.processes.append(process)
        return process

    def add_worker(self, name: str) -> subprocess.Popen[bytes]:
        # --no-nanny: the worker is this process itself, so killing it kills the worker
        process = self._start(
            [sys.executable, "-m", "distributed.cli.dask_worker", self.address, "--nthreads", "1",
             "--no-nanny", "--no-dashboard", "--name", name],
            name,
        )  # fmt: skip
        self.workers[name] = process
        return process

    def wait_for_workers(self, count: int) -> None:
        from distributed import Client

        with Client(self.address, timeout=READY_TIMEOUT_S) as client:
            client.wait_for_workers(count, timeout=READY_TIMEOUT_S)

    def stop(self) -> None:
        for process in reversed(self.processes):
            if process.poll() is None:
                process.kill()
        for process in self.processes:
            process.wait(timeout=30)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Cluster]:
    running = Cluster(tmp_path_factory.mktemp("dask"))
    try:
        running.add_worker("w1")
        running.add_worker("w2")
        running.wait_for_workers(2)
        yield running
    finally:
        running.stop()


def test_a_real_scheduler_and_two_workers_give_the_serial_results(
    tmp_path: Path,
    tiny: tuple[Path, dict[str, dict[str, Any]]],
    cluster: Cluster,
    capsys: pytest.CaptureFixture[str],
) -> None:
    path, serial = tiny
    out = tmp_path / "out"
    status = main(
        ["campaign", str(path), "--scheduler", cluster.address, "--out", str(out), "--json", "--quiet"]
    )
    summary = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert status == 0
    assert (summary["finished"], summary["ran"], summary["scheduler"]) == (6, 6, cluster.address)
    records = _points(out)
    _same_as_serial(records, serial)
    # run on those worker processes, not here
    worker_pids = {p.pid for p in cluster.workers.values()}
    assert {r["run"]["pid"] for r in records.values()} <= worker_pids


def test_a_stopped_campaign_resumes_without_recomputing_its_finished_points(
    tmp_path: Path,
    tiny: tuple[Path, dict[str, dict[str, Any]]],
    cluster: Cluster,
    capsys: pytest.CaptureFixture[str],
) -> None:
    path, serial = tiny
    out = tmp_path / "out"
    args = ["campaign", str(path), "--scheduler", cluster.address, "--out", str(out), "--json", "--quiet"]
    assert main([*args, "--limit", "3"]) == 0
    first = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert (first["finished"], first["ran"], first["resumed"]) == (3, 3, 0)
    before = _points(out)
    assert sorted(before) == ["p00000", "p00001", "p00002"]
    assert main(args) == 0
    second = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert (second["finished"], second["ran"], second["resumed"]) == (6, 3, 3)
    after = _points(out)
    _same_as_serial(after, serial)
    for point_id, record in before.items():
        assert after[point_id]["run"] == record["run"]  # the same run: not computed again
    assert len({r["run"]["run_id"] for r in after.values()}) == 6
    # a point that recorded an error (the machine's, say) is run again on the next resume
    broken = out / "points" / "p00004.json"
    record = json.loads(broken.read_text())
    broken.write_text(json.dumps({**record, "passed": False, "error": "MemoryError: the worker's"}))
    assert main(args) == 0
    third = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert (third["finished"], third["ran"], third["resumed"]) == (6, 1, 5)
    rerun = _points(out)
    assert rerun["p00004"]["error"] is None and rerun["p00004"]["run"] != record["run"]
    _same_as_serial(rerun, serial)
    after = rerun
    # the same folder from a changed spec is refused
    changed = _spec()
    changed["seed"] = 12
    other = _write_spec(tmp_path / "changed", changed)
    assert main(["campaign", str(other), "--scheduler", cluster.address, "--out", str(out)]) == 2
    assert f"error: {out}: holds campaign 'tiny'" in capsys.readouterr().err
    assert _points(out) == after


def test_a_ctrl_c_keeps_the_finished_points_with_their_table_and_report_and_the_cli_says_so(
    tmp_path: Path,
    tiny: tuple[Path, dict[str, dict[str, Any]]],
    cluster: Cluster,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    import hil_plant.campaign.run as campaign_run

    path, serial = tiny
    out = tmp_path / "out"
    real = campaign_run.run_campaign

    def interrupted(*args: Any, **kwargs: Any) -> dict[str, Any]:
        seen: list[str] = []

        def ctrl_c(record: dict[str, Any], engine: Engine) -> None:
            seen.append(record["id"])
            if len(seen) == 2:
                raise KeyboardInterrupt  # what the terminal's Ctrl-C raises in the client

        return real(*args, **{**kwargs, "on_point": ctrl_c})

    monkeypatch.setattr(campaign_run, "run_campaign", interrupted)
    args = ["campaign", str(path), "--scheduler", cluster.address, "--out", str(out), "--quiet"]
    assert main(args) == 130
    assert f"campaign stopped: 2 finished points are kept in {out}" in capsys.readouterr().err
    kept = _points(out)
    assert len(kept) == 2
    pq = pytest.importorskip("pyarrow.parquet")
    assert sorted(pq.read_table(out / "results.parquet").column("point").to_pylist()) == sorted(kept)
    assert (out / "report.html").is_file()
    monkeypatch.setattr(campaign_run, "run_campaign", real)
    assert main([*args, "--json"]) == 0
    resumed = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert (resumed["finished"], resumed["ran"], resumed["resumed"]) == (6, 4, 2)
    _same_as_serial(_points(out), serial)


def test_the_engine_gives_back_a_task_that_raised_as_its_error(cluster: Cluster) -> None:
    with Engine(cluster.address) as engine:
        got = {item: (result, error) for item, result, error in engine.unordered(int, ["7", "x"], retries=0)}
    assert got["7"] == (7, None)
    assert got["x"][0] is None and isinstance(got["x"][1], ValueError)


def test_bench_campaign_overhead_times_empty_points_on_the_engine(
    cluster: Cluster, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["bench", "campaign-overhead", "--points", "40", "--scheduler", cluster.address]) == 0
    figures = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert (figures["points"], figures["workers"], figures["scheduler"]) == (40, 2, cluster.address)
    assert figures["per_point_ms"] == pytest.approx(1000.0 * figures["wall_s"] / 40, rel=0.01, abs=0.002)
    assert figures["per_point_worker_ms"] == pytest.approx(2 * figures["per_point_ms"], rel=0.01, abs=0.002)


def test_a_worker_killed_mid_campaign_loses_no_point_and_counts_none_twice(
    tmp_path: Path,
    tiny: tuple[Path, dict[str, dict[str, Any]]],
    cluster: Cluster,
) -> None:
    path, serial = tiny
    victim = cluster.add_worker("victim")
    cluster.wait_for_workers(3)
    killed: dict[str, Any] = {}

    def kill_the_victim(record: dict[str, Any], engine: Engine) -> None:
        if killed:
            return
        address = next(
            a
            for a, w in engine.client.scheduler_info(n_workers=-1)["workers"].items()
            if w.get("name") == "victim"
        )
        # a bounded poll until the victim holds a point, then it dies with that point in hand
        deadline = time.monotonic() + READY_TIMEOUT_S
        while not engine.client.processing(workers=[address]).get(address):
            assert time.monotonic() < deadline, "the victim never took a point"
            time.sleep(0.01)
        killed["in_hand"] = list(engine.client.processing(workers=[address])[address])
        killed["done_before"] = set(_points(tmp_path / "out"))
        victim.kill()
        victim.wait(timeout=30)

    spec = load_spec(path)
    summary = run_campaign(spec, tmp_path / "out", scheduler=cluster.address, on_point=kill_the_victim)
    assert killed["in_hand"], "the victim died holding no point: nothing was tested"
    assert summary["lost"] == []
    assert (summary["finished"], summary["ran"]) == (6, 6)  # every point once
    records = _points(tmp_path / "out")
    _same_as_serial(records, serial)
    # the points the victim held were run again elsewhere: none of the later records is the victim's
    for point_id, record in records.items():
        if point_id not in killed["done_before"]:
            assert record["run"]["pid"] != victim.pid, point_id
