"""The frame log of a run, in the format its user's tools read, written through python-can's writers.

===========  ================  ===============================================================
format       file              read by
===========  ================  ===============================================================
``candump``  ``frames.log``    ``canplayer``, ``candump``-style tools, ``can.LogReader``, cantools
``blf``      ``frames.blf``    CANoe, CANalyzer (Vector binary logging format), ``can.BLFReader``
``asc``      ``frames.asc``    CANoe, CANalyzer (Vector ASCII), ``can.ASCReader``
``mf4``      ``frames.mf4``    ASAM MDF 4 tools, ``can.MF4Reader`` (needs the ``mf4`` extra: asammdf)
``csv``      ``frames.csv``    spreadsheets, ``can.CSVReader``
===========  ================  ===============================================================

``--frames FILE`` chooses by the extension, as ``can.Logger`` does (``.log`` is candump).

candump is the default and the fastest: a classic data frame is formatted here, byte for byte as
python-can's ``CanutilsLogWriter`` would (``tests/test_runtime_recorder_format.py`` holds it to
that), at a third of its cost. Every other format goes through python-can's own writer. The binary
writers keep part of the file in memory: BLF compresses whole blocks, and MF4 (asammdf) writes the
file only when the log is closed, so a run killed with SIGKILL loses the MF4 log (SIGINT and
SIGTERM close it).
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hil_plant.errors import ConfigError

if TYPE_CHECKING:
    import can

__all__ = ["FRAME_LOG_FILES", "FRAME_LOG_FORMATS", "FrameLog", "frame_log_format"]

#: format name -> the file name it gets in a ``--log`` folder
FRAME_LOG_FILES: dict[str, str] = {
    "candump": "frames.log",
    "blf": "frames.blf",
    "asc": "frames.asc",
    "mf4": "frames.mf4",
    "csv": "frames.csv",
}
FRAME_LOG_FORMATS: tuple[str, ...] = tuple(FRAME_LOG_FILES)
_FORMAT_BY_SUFFIX: dict[str, str] = {Path(name).suffix: fmt for fmt, name in FRAME_LOG_FILES.items()}


def frame_log_format(path: str | Path) -> str:
    """The format a frame log file's extension names (``.log`` is candump)."""
    suffix = Path(path).suffix.lower()
    fmt = _FORMAT_BY_SUFFIX.get(suffix)
    if fmt is None:
        known = ", ".join(sorted(_FORMAT_BY_SUFFIX))
        raise ConfigError(str(path), f"a frame log's extension names its format ({known}), got {suffix!r}")
    return fmt


def _open_writer(path: Path, fmt: str, channel: str) -> Any:
    # python-can is imported here, not at the top: the CLI reads this module's tables to build
    # its options, and `hil-plant --help` should not pay for python-can
    import can

    if fmt == "candump":
        return can.CanutilsLogWriter(path, channel=channel)
    if fmt == "mf4":
        try:
            import asammdf  # noqa: F401  (python-can's MF4Writer needs it)
        except ImportError as err:
            raise ConfigError(
                str(path), "MF4 needs asammdf: pip install 'hil_plant[mf4]' (or pick blf, asc, candump, csv)"
            ) from err
    return can.Logger(path)


class FrameLog:
    """One run's frame log at ``path`` in ``fmt`` (one of ``FRAME_LOG_FORMATS``)."""

    def __init__(self, path: str | Path, fmt: str = "candump", channel: str = "vcan0") -> None:
        if fmt not in FRAME_LOG_FILES:
            raise ConfigError(
                "--log-format", f"unknown format {fmt!r} (known: {', '.join(FRAME_LOG_FORMATS)})"
            )
        self.path = Path(path)
        self.format = fmt
        self.channel = channel
        try:
            self._writer = _open_writer(self.path, fmt, channel)
        except OSError as err:
            raise ConfigError(str(path), f"cannot write the frame log: {err.strerror or err}") from err
        # The channel as CanutilsLogWriter writes it: a number n becomes can<n>.
        self._log_channel = f"can{channel}" if str(channel).isdigit() else channel

    def write(self, frames: Iterable[can.Message]) -> int:
        """Log frames (already stamped with the loop's time); how many. OSError/ValueError propagate."""
        if self.format != "candump":
            return self._write_through_writer(frames)
        writer = self._writer
        channel = self.channel
        write = writer.file.write
        log_channel = self._log_channel
        count = 0
        for frame in frames:
            # One bus, one interface name: frames received on a virtual bus carry its channel
            # object, frames sent carry none.
            frame.channel = channel
            data = frame.data
            if (
                frame.is_error_frame
                or frame.is_remote_frame
                or frame.is_fd
                or not isinstance(data, bytes | bytearray)
            ):
                writer.on_message_received(frame)
            else:
                # CanutilsLogWriter.on_message_received's line for a classic data frame, the
                # same bytes at a third of the cost: a timestamp before the first frame's is
                # written as the first frame's (python-can keeps only the first).
                first = writer.last_timestamp
                timestamp = frame.timestamp
                if first is None:
                    first = writer.last_timestamp = timestamp or 0.0
                if timestamp is None or timestamp < first:
                    timestamp = first
                frame_id = frame.arbitration_id
                id_text = f"{frame_id:08X}" if frame.is_extended_id else f"{frame_id:03X}"
                eol = " R\n" if frame.is_rx else " T\n"
                write(f"({timestamp:f}) {log_channel} {id_text}#{data.hex().upper()}{eol}")
            count += 1
        return count

    def _write_through_writer(self, frames: Iterable[can.Message]) -> int:
        on_message = self._writer.on_message_received
        count = 0
        for frame in frames:
            # The binary formats number their channels (1, 2, ...); a virtual bus's channel object
            # or a name like vcan0 is not one, so every frame goes on the writer's own channel.
            frame.channel = None
            on_message(frame)
            count += 1
        return count

    def flush(self) -> None:
        """Push what the writer has handed to its file to the disk (MF4 keeps it until close)."""
        file = getattr(self._writer, "file", None)
        if file is not None and not file.closed:
            file.flush()

    def close(self) -> None:
        self._writer.stop()
