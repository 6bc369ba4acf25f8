"""What a plant loop run leaves in its log folder (``hil-plant run --log DIR``).

``DIR/frames.log``
    Every frame the plant received and sent, in the order it handled them, in the candump ``-L``
    format (python-can's ``CanutilsLogWriter``: ``(1712.000123) vcan0 180#0A1B... T``; ``R``
    received, ``T`` sent). ``can.LogReader`` reads it back; ``canplayer`` replays it. With
    ``frame_format`` (``--log-format``) it is ``frames.blf``, ``.asc``, ``.mf4`` or ``.csv``
    instead, written by python-can's writers (``hil_plant.runtime.frame_log``); ``frames_path``
    (``--frames FILE``) puts it anywhere, its extension choosing the format, with or without the
    folder. Timestamps are the loop's clock when it handled the frame: Unix time on the wall clock,
    seconds since the start in simulated time (so a simulated run gives the same file every time).
    Every frame is logged under the one channel name given (the bus's: ``vcan0``, ``can0``).
``DIR/signals.csv``
    One row per loop frame: ``time_s``, the plant's inputs (commands) as the step applied them, the
    readings at ``time_s`` (before the step, the layout of ``hil-plant simulate``: replaying the
    commands through ``simulate`` gives the readings back), then the status columns.
``DIR/summary.json``
    The run's summary, the same JSON ``hil-plant run`` prints last, with ``"complete": true``.
    While the run goes on it is rewritten every ``summary_interval_s`` of wall time (1 s) with
    ``"complete": false``, right after the logs are flushed and each time whole (a rename), so a
    run killed with SIGKILL or by a power cut leaves a summary at most that old whose frame counts
    are those of the flushed frames.log and signals.csv.

The loop calls ``frames()`` and ``row()`` after a frame's deadline-critical part, and the files are
flushed at least every ``flush_interval_s`` of wall time and at ``close()``, so an interrupted run
loses at most that much. A write error (a full disk: ENOSPC; a folder that became unwritable)
stops the recording, is counted, is said once through ``on_error`` as it happens, and never stops
the loop; what was flushed before it stays on disk, readable.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import IO, Any

import can

from hil_plant.errors import ConfigError
from hil_plant.runtime.frame_log import FRAME_LOG_FILES, FrameLog, frame_log_format

__all__ = ["FRAMES_LOG", "SIGNALS_CSV", "SUMMARY_JSON", "RunRecorder", "write_json_atomic"]

FRAMES_LOG = "frames.log"
SIGNALS_CSV = "signals.csv"
SUMMARY_JSON = "summary.json"


def write_json_atomic(path: Path, data: Any) -> None:
    """Write JSON beside ``path`` and rename it into place: never half a file under the name."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=False) + "\n", encoding="utf-8")
    os.replace(tmp, path)


class RunRecorder:
    """Frame log, signals CSV and summary of one run in ``folder`` (module docstring)."""

    def __init__(
        self,
        folder: str | Path | None,
        header: Sequence[str],
        channel: str = "vcan0",
        flush_interval_s: float = 0.5,
        frame_format: str = "candump",
        frames_path: str | Path | None = None,
        summary_interval_s: float = 1.0,
        on_error: Callable[[str], None] | None = None,
    ) -> None:
        self.on_error = on_error
        self.folder = Path(folder) if folder is not None else None
        if frames_path is not None:
            frame_format = frame_log_format(frames_path)
        elif self.folder is not None:
            frames_path = self.folder / FRAME_LOG_FILES.get(frame_format, FRAMES_LOG)
        self._csv: IO[str] | None = None
        try:
            if self.folder is not None:
                self.folder.mkdir(parents=True, exist_ok=True)
                # Open for the whole run, closed by close(): a with-block cannot span the loop's frames.
                self._csv = open(  # noqa: SIM115
                    self.folder / SIGNALS_CSV, "w", encoding="utf-8", newline=""
                )
            elif frames_path is not None:
                Path(frames_path).parent.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise ConfigError(str(folder), f"cannot write the run's logs: {err.strerror or err}") from err
        self.header = tuple(header)
        if self._csv is not None:
            self._csv.write(",".join(self.header) + "\n")
        self._row_format = ",".join(["%.10g"] * len(self.header)) + "\n"
        self.channel = channel
        self._frames = FrameLog(frames_path, frame_format, channel) if frames_path is not None else None
        self.frames_path = Path(frames_path) if frames_path is not None else None
        self.frame_format = frame_format
        self.flush_interval_s = flush_interval_s
        self._next_flush_s = time.monotonic() + flush_interval_s
        self.summary_interval_s = summary_interval_s
        self._next_summary_s = time.monotonic() + summary_interval_s
        self.summaries_written = 0
        self.rows = 0
        self.frames_logged = 0
        self.errors = 0
        self.last_error: str | None = None
        self._open = True

    def _fail(self, err: Exception) -> None:
        self.errors += 1
        self.last_error = f"{type(err).__name__}: {err}"
        if self._open and self.on_error is not None:
            self.on_error(f"log: recording stopped: {self.last_error}; the plant runs on")
        self._open = False

    def frames(self, frames: Iterable[can.Message]) -> None:
        """Log frames (already stamped with the loop's time)."""
        if not self._open or self._frames is None:
            return
        try:
            self.frames_logged += self._frames.write(frames)
        except (OSError, ValueError) as err:
            self._fail(err)

    def row(self, values: Sequence[float]) -> None:
        """One CSV row in header order."""
        if not self._open or self._csv is None:
            return
        try:
            self._csv.write(self._row_format % tuple(values))
            self.rows += 1
        except (OSError, ValueError, TypeError) as err:
            self._fail(err)

    def tick(self, summary: Callable[[], dict[str, Any]] | None = None) -> None:
        """Flush when ``flush_interval_s`` of wall time has passed since the last flush; every
        ``summary_interval_s``, flush and write ``summary()`` as the run's summary so far."""
        now_s = time.monotonic()
        if summary is not None and self.folder is not None and now_s >= self._next_summary_s:
            self._next_summary_s = now_s + self.summary_interval_s
            self._next_flush_s = now_s + self.flush_interval_s
            self.flush()  # first: the summary then counts no frame the files do not hold
            if self._open:
                self._write_summary({**summary(), "complete": False})
        elif now_s >= self._next_flush_s:
            self._next_flush_s = now_s + self.flush_interval_s
            self.flush()

    def _write_summary(self, summary: dict[str, Any]) -> None:
        try:
            write_json_atomic(self.folder / SUMMARY_JSON, summary)  # type: ignore[operator]
            self.summaries_written += 1
        except (OSError, TypeError, ValueError) as err:
            self.errors += 1
            self.last_error = f"{type(err).__name__}: {err}"

    def flush(self) -> None:
        if not self._open:
            return
        try:
            if self._csv is not None:
                self._csv.flush()
            if self._frames is not None:
                self._frames.flush()
        except (OSError, ValueError) as err:
            self._fail(err)

    def close(self, summary: dict[str, Any] | None = None) -> None:
        """Flush and close the files and write ``summary.json``; safe to call twice."""
        self.flush()
        closers = [f.close for f in (self._csv, self._frames) if f is not None]
        for close in closers:
            try:
                close()
            except (OSError, ValueError) as err:
                self._fail(err)
        self._open = False
        if summary is not None and self.folder is not None:
            self._write_summary(summary)

    def as_dict(self) -> dict[str, Any]:
        return {
            "folder": str(self.folder) if self.folder is not None else None,
            "frames": str(self.frames_path) if self.frames_path is not None else None,
            "frame_format": self.frame_format,
            "rows": self.rows,
            "frames_logged": self.frames_logged,
            "errors": self.errors,
            "last_error": self.last_error,
        }
