"""A tiny progress bar on stderr for the steps of a long plan (no dependency).

On a terminal it redraws one line (``\\r``) at most ``max_rate_hz`` times a second::

    [########----------------]  3/9  Rpl step up 7.5e9 -> 6e10 at 50 rad/s   2.1 s

Anywhere else (a CI log, a pipe) it prints one plain line per step, so the log stays readable.
"""

from __future__ import annotations

import time
from typing import TextIO

__all__ = ["ProgressBar"]


class ProgressBar:
    """Steps done out of ``total``, the current step's name and the wall time so far."""

    def __init__(self, stream: TextIO, total: int, width: int = 24, max_rate_hz: float = 10.0) -> None:
        self.stream = stream
        self.total = max(total, 1)
        self.width = width
        self.min_interval_s = 1.0 / max_rate_hz
        self.interactive = bool(getattr(stream, "isatty", lambda: False)())
        self._last_draw = -1.0e9
        self._last_line_length = 0
        self._started = time.monotonic()
        self.closed = False

    def update(self, done: int, label: str, elapsed_s: float | None = None, force: bool = True) -> None:
        """Show ``done`` of ``total`` steps, now on ``label``."""
        if self.closed:
            return
        now = time.monotonic()
        if not force and now - self._last_draw < self.min_interval_s:
            return
        self._last_draw = now
        elapsed = now - self._started if elapsed_s is None else elapsed_s
        filled = round(self.width * min(done, self.total) / self.total)
        bar = "#" * filled + "-" * (self.width - filled)
        line = f"[{bar}] {done:>2}/{self.total}  {label[:48]:<48} {elapsed:6.1f} s"
        if self.interactive:
            pad = " " * max(0, self._last_line_length - len(line))
            self.stream.write("\r" + line + pad)
            self._last_line_length = len(line)
        else:
            self.stream.write(line.rstrip() + "\n")
        self.stream.flush()

    def __call__(self, done: int, label: str, elapsed_s: float) -> None:
        self.update(done, label, elapsed_s)

    def close(self) -> None:
        if not self.closed and self.interactive:
            self.stream.write("\n")
            self.stream.flush()
        self.closed = True
