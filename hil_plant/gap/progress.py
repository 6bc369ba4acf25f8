"""A tiny progress bar on stderr for the long stages of the gap diagnosis (no dependency).

It draws ``stage [#####.....] 5/10 1.2 s`` on one line, rewritten in place with a carriage return
when stderr is a terminal, and prints one line per stage otherwise (logs and CI), so a redirected
stderr is not filled with redraws. ``quiet=True`` silences it (tests, the benchmark's inner runs).
"""

from __future__ import annotations

import sys
import time
from types import TracebackType
from typing import TextIO

BAR_WIDTH = 24


class Progress:
    """Progress of one stage: ``with Progress("screen", total) as bar: bar.advance()``."""

    def __init__(self, stage: str, total: int, quiet: bool = False, stream: TextIO | None = None) -> None:
        self.stage = stage
        self.total = max(int(total), 1)
        self.done = 0
        self.quiet = quiet
        self.stream = stream if stream is not None else sys.stderr
        self.started = time.perf_counter()
        self._interactive = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last_draw = 0.0

    def __enter__(self) -> Progress:
        self._draw(force=True)
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.done = self.total
        self._draw(force=True, final=True)

    def advance(self, steps: int = 1) -> None:
        self.done = min(self.done + steps, self.total)
        self._draw()

    def _draw(self, force: bool = False, final: bool = False) -> None:
        if self.quiet:
            return
        now = time.perf_counter()
        # redraw at most ten times a second: drawing must not cost what the stage costs
        if not force and now - self._last_draw < 0.1:
            return
        self._last_draw = now
        filled = round(BAR_WIDTH * self.done / self.total)
        line = (
            f"{self.stage:<14} [{'#' * filled}{'.' * (BAR_WIDTH - filled)}] "
            f"{self.done}/{self.total} {now - self.started:5.1f} s"
        )
        if self._interactive:
            self.stream.write("\r" + line + ("\n" if final else ""))
        elif final:
            self.stream.write(line + "\n")
        self.stream.flush()
