"""The live one-line status of a running plant loop, on a terminal.

About four times a second (wall time) the line is rewritten in place (carriage return, erase to the
end of the line) with what an engineer at the bench looks at: plant time, the frame rate actually
achieved, lateness p99, overruns, the RX state and the key readings with their names, units and
setpoint (the rig's ``status_fields``): ``t 12.30 s | 1000 Hz | ... | speed 49.99 rad/s (set
50.00) | valve 4.18 mA | p_motor_in 58.4 bar``. Nothing is written when the stream is not a
terminal, so a log file or a pipe to ``jq`` sees only the summary on stdout.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, TextIO

if TYPE_CHECKING:
    from hil_plant.rigs.spec import StatusField

__all__ = ["StatusLine", "format_fields"]

# The fields shown per rig are its declaration's ``status_fields`` (hil_plant.rigs.spec.Rig).


def format_fields(
    fields: Sequence[StatusField], values: Mapping[str, float], setpoints: Mapping[str, float]
) -> str:
    """``speed 49.99 rad/s (set 50.00) | valve 4.18 mA | ...``: each field present in ``values``,
    with the setpoint where a controller follows one for that signal."""
    parts = []
    for field in fields:
        if field.name not in values:
            continue
        text = f"{field.label} {float(values[field.name]):.{field.digits}f} {field.unit}"
        if field.name in setpoints:
            text += f" (set {float(setpoints[field.name]):.{field.digits}f})"
        parts.append(text)
    return " | ".join(parts)


class StatusLine:
    """Rewrites one line of ``stream`` at most every ``interval_s`` of wall time."""

    def __init__(
        self,
        stream: TextIO,
        interval_s: float = 0.25,
        enabled: bool | None = None,
        now_s: Callable[[], float] = time.monotonic,
    ) -> None:
        self.stream = stream
        self.interval_s = interval_s
        if enabled is None:
            try:
                enabled = stream.isatty()
            except (AttributeError, ValueError):
                enabled = False
        self.enabled = enabled
        self._now_s = now_s
        self._next_s = now_s() + interval_s
        self._shown = False
        self.updates = 0

    def restart(self) -> None:
        """Count the first interval from now (the loop's start, not the line's construction)."""
        self._next_s = self._now_s() + self.interval_s

    def tick(self, text: Callable[[], str]) -> None:
        """Show ``text()`` if the interval has passed; ``text`` is called only then."""
        if not self.enabled:
            return
        now_s = self._now_s()
        if now_s < self._next_s:
            return
        self._next_s = now_s + self.interval_s
        try:
            self.stream.write("\r" + text() + "\x1b[K")
            self.stream.flush()
        except (OSError, ValueError):
            self.enabled = False
            return
        self._shown = True
        self.updates += 1

    def close(self) -> None:
        """End the line so the next output starts on a fresh one."""
        if self._shown:
            try:
                self.stream.write("\n")
                self.stream.flush()
            except (OSError, ValueError):
                pass
            self._shown = False
