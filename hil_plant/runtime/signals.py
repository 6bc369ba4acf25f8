"""Stop a fixed-rate loop cleanly on SIGINT and SIGTERM.

The handler only calls ``request_stop`` (which sets a flag), so it is safe at any point of a frame:
Python runs it between bytecodes in the main thread and resumes an interrupted ``time.sleep``
(PEP 475). The loop then ends after its current frame and its caller flushes every log. The
previous handlers come back when the ``with`` block ends.
"""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from types import FrameType
from typing import Any

__all__ = ["STOP_SIGNALS", "stop_on_signals"]

STOP_SIGNALS: tuple[signal.Signals, ...] = (signal.SIGINT, signal.SIGTERM)


@contextmanager
def stop_on_signals(request_stop: Callable[[], None]) -> Iterator[list[int]]:
    """Within the block, SIGINT/SIGTERM call ``request_stop()``; yields the signals received."""
    received: list[int] = []
    previous: dict[signal.Signals, Any] = {}

    def handler(signum: int, frame: FrameType | None) -> None:
        received.append(signum)
        request_stop()

    for signum in STOP_SIGNALS:
        # Outside the main thread signal() refuses: whoever runs the loop stops it another way.
        with contextlib.suppress(ValueError):
            previous[signum] = signal.signal(signum, handler)
    try:
        yield received
    finally:
        for stop_signal, old in previous.items():
            signal.signal(stop_signal, old)
