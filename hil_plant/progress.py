"""A tiny progress bar on stderr for long work (no dependency), shared by ``hil-plant accept`` and
``hil-plant diagnose``.

On a terminal it redraws one line (``\\r``) at most ``max_rate_hz`` times a second::

    [########----------------]  3/9  Rpl step up 7.5e9 -> 6e10 at 50 rad/s   2.1 s

Anywhere else (a CI log, a pipe) a redrawn line would fill the log, so it prints plain lines: one
per step (``every_step=True``, the acceptance plan's steps), or only the last state at ``close()``
(``every_step=False``, the diagnosis's stages, which advance many times).

``ProgressBar`` is the bar; ``Stage`` is one stage of work as a context manager
(``with Stage("screen", 13) as bar: bar.advance()``), silenced by ``quiet=True``.
"""

from __future__ import annotations

import sys
import time
from types import TracebackType
from typing import TextIO

__all__ = ["ProgressBar", "Stage"]


class ProgressBar:
    """Steps done out of ``total``, the current step's name and the wall time so far."""

    def __init__(
        self,
        stream: TextIO,
        total: int,
        width: int = 24,
        max_rate_hz: float = 10.0,
        every_step: bool = True,
    ) -> None:
        self.stream = stream
        self.total = max(total, 1)
        self.width = width
        self.min_interval_s = 1.0 / max_rate_hz
        self.every_step = every_step
        self.interactive = bool(getattr(stream, "isatty", lambda: False)())
        self._last_draw = -1.0e9
        self._last_line_length = 0
        self._last_line = ""
        self._started = time.monotonic()
        self.closed = False

    def update(self, done: int, label: str, elapsed_s: float | None = None, force: bool = True) -> None:
        """Show ``done`` of ``total`` steps, now on ``label``."""
        if self.closed:
            return
        now = time.monotonic()
        elapsed = now - self._started if elapsed_s is None else elapsed_s
        filled = round(self.width * min(done, self.total) / self.total)
        bar = "#" * filled + "-" * (self.width - filled)
        line = f"[{bar}] {done:>2}/{self.total}  {label[:48]:<48} {elapsed:6.1f} s"
        self._last_line = line
        # redraw at most max_rate_hz times a second: drawing must not cost what the work costs
        if not force and now - self._last_draw < self.min_interval_s:
            return
        self._last_draw = now
        if self.interactive:
            pad = " " * max(0, self._last_line_length - len(line))
            self.stream.write("\r" + line + pad)
            self._last_line_length = len(line)
        elif self.every_step:
            self.stream.write(line.rstrip() + "\n")
        else:
            return
        self.stream.flush()

    def __call__(self, done: int, label: str, elapsed_s: float) -> None:
        self.update(done, label, elapsed_s)

    def say(self, message: str) -> None:
        """One line on what the work waits for, before its first step shows (a cluster starting, a
        plant compiling): on a terminal above the bar, elsewhere as a line of its own."""
        if self.closed:
            return
        if self.interactive and self._last_line_length:
            self.stream.write("\r" + " " * self._last_line_length + "\r")
            self._last_line_length = 0
        self.stream.write(message + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.closed:
            return
        if self.interactive:
            self.stream.write("\n")
            self.stream.flush()
        elif not self.every_step and self._last_line:
            self.stream.write(self._last_line.rstrip() + "\n")
            self.stream.flush()
        self.closed = True


class Stage:
    """One stage of work: ``with Stage("screen", total) as bar: bar.advance()``.

    The bar shows the stage's name; outside a terminal it prints one line when the stage ends.
    """

    def __init__(self, stage: str, total: int, quiet: bool = False, stream: TextIO | None = None) -> None:
        self.stage = stage
        self.done = 0
        self.quiet = quiet
        self._bar = ProgressBar(stream if stream is not None else sys.stderr, total, every_step=False)
        self.total = self._bar.total

    def __enter__(self) -> Stage:
        if not self.quiet:
            self._bar.update(0, self.stage)
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.done = self.total
        if not self.quiet:
            self._bar.update(self.done, self.stage)
            self._bar.close()

    def advance(self, steps: int = 1) -> None:
        self.done = min(self.done + steps, self.total)
        if not self.quiet:
            self._bar.update(self.done, self.stage, force=False)
