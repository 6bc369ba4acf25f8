"""What the vcan tests share: their child processes and how they wait for them.

Each scenario runs the plant, the reference controller or can-utils as processes of their own, with
their output in files that a failing test can show. Inside the emulated VM a process start costs
most of a minute and Python runs several times slower, so nothing waits a fixed time: every wait
polls a condition with a generous time-out, and gives up early when a process it depends on died.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import time
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

import can
import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]
CHANNEL = "vcan0"
EXIT_TIMEOUT_S = 120.0
POLL_S = 1.0


def require_tool(name: str) -> str:
    path = shutil.which(name)
    if path is None:
        pytest.skip(f"{name} not found: install can-utils (tools/install_vm_deps.sh)")
    return path


def child_env(cache_dir: Path) -> dict[str, str]:
    """The environment of a child in the guest.

    The project tree is read-only there: numba keeps its compiled model in a writable folder, so
    that at most the first plant start of the session compiles. A cache the VM runner already
    provides (warmed on the host) wins.
    """
    env = dict(os.environ)
    env.setdefault("NUMBA_CACHE_DIR", str(cache_dir))
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    return env


def text_of(path: Path) -> str:
    """A file another process may still be writing, or has not made yet."""
    try:
        return path.read_text(errors="replace")
    except FileNotFoundError:
        return ""


class Child:
    """A child process with its stdout and stderr in ``folder/name.out`` and ``.err``."""

    def __init__(self, command: list[str], folder: Path, name: str, env: dict[str, str]) -> None:
        folder.mkdir(parents=True, exist_ok=True)
        self.stdout_path = folder / f"{name}.out"
        self.stderr_path = folder / f"{name}.err"
        self._out: IO[bytes] = open(self.stdout_path, "wb")  # noqa: SIM115 (closed by stop)
        self._err: IO[bytes] = open(self.stderr_path, "wb")  # noqa: SIM115
        self.popen = subprocess.Popen(command, cwd=REPO_ROOT, stdout=self._out, stderr=self._err, env=env)

    @property
    def stdout(self) -> str:
        return text_of(self.stdout_path)

    @property
    def stderr(self) -> str:
        return text_of(self.stderr_path)

    def stop(self, sig: int = signal.SIGTERM) -> int:
        """Send ``sig`` unless it has ended; its exit status (killed when it does not end)."""
        if self.popen.poll() is None:
            self.popen.send_signal(sig)
        try:
            code = self.popen.wait(timeout=EXIT_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            self.popen.kill()
            code = self.popen.wait(timeout=EXIT_TIMEOUT_S)
        self._out.close()
        self._err.close()
        return code

    def last_json(self) -> dict[str, Any]:
        """The JSON summary on its last line of stdout."""
        lines = self.stdout.strip().splitlines()
        assert lines, f"no output from {self.popen.args!r}; stderr: {self.stderr[-2000:]}"
        result: dict[str, Any] = json.loads(lines[-1])
        return result


def wait_for(what: str, condition: Callable[[], bool], timeout_s: float, *watched: Child) -> None:
    """Poll ``condition`` until it holds; fail after ``timeout_s`` or when a watched child ended."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        for child in watched:
            if child.popen.poll() is not None:
                pytest.fail(
                    f"{what}: {child.popen.args!r} exited with {child.popen.returncode}: "
                    f"{child.stderr[-2000:]}"
                )
        if time.monotonic() > deadline:
            pytest.fail(f"{what}: not within {timeout_s:.0f} s")
        time.sleep(POLL_S)  # a polling interval, not a wait for time to pass


def read_tail(path: Path, max_bytes: int, since: int = 0) -> str:
    """The complete lines written after byte ``since`` of a file that is still being written, the
    last ``max_bytes`` of them at most."""
    try:
        with open(path, "rb") as handle:
            size = handle.seek(0, os.SEEK_END)
            start = max(since, size - max_bytes)
            handle.seek(start)
            data = handle.read().decode("utf-8", errors="replace")
    except FileNotFoundError:
        return ""
    if start > since:
        data = data[data.find("\n") + 1 :]  # the first line is cut
    return data[: data.rfind("\n") + 1]  # and so may be the last (a partial flush)


def candump_frames(path: Path, since: int = 0, max_bytes: int = 1 << 40) -> list[can.Message]:
    """Frames of a ``candump -L`` file after byte ``since`` (its last ``max_bytes`` at most)."""
    complete = path.with_name(path.stem + ".complete.log")
    complete.write_text(read_tail(path, max_bytes, since))
    with can.LogReader(complete) as reader:
        return list(reader)
