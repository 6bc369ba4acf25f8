"""Opening a lost bus again without holding up the plant loop (``bus.on_loss: reconnect``).

One ``BusOpening`` is one attempt: it calls the bus factory (``open_bus`` of the loop's bus
config, or one a test injects) either at once, in the caller's thread (``threaded=False``: the
simulated clock's lockstep, where no wall time is kept and the result must be reproducible), or
in a daemon thread of its own (``threaded=True``: the wall clock). In a thread the loop only
polls ``done`` once a frame: a backend whose open takes long (a USB adapter's driver, a vendor
library probing hardware) costs the loop nothing but the GIL slices the open itself takes, and an
open that never returns leaves the loop running with that attempt pending. python-can's
SocketCAN open is a ``socket()`` and a ``bind()``: microseconds, failing at once with ENODEV
while the interface is gone.

An attempt the loop no longer wants (the run ended while it was pending) is ``abandon()``-ed: a
bus it opens after that is shut down by the opening thread, so nothing is left open.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import can

from hil_plant.bus.open_bus import shutdown_quietly

__all__ = ["BusFactory", "BusOpening"]

#: Opens a new bus for the plant loop; raises (anything) when it cannot.
BusFactory = Callable[[], can.BusABC]


class BusOpening:
    """One attempt at opening a bus (module docstring)."""

    def __init__(self, factory: BusFactory, *, threaded: bool) -> None:
        self._factory = factory
        self._done = threading.Event()
        self._lock = threading.Lock()
        self._abandoned = False
        self.bus: can.BusABC | None = None
        self.error: str | None = None
        # Wall time the factory took, once done (s).
        self.open_s = 0.0
        if threaded:
            threading.Thread(target=self._open, name="hil-plant-bus-open", daemon=True).start()
        else:
            self._open()

    @property
    def done(self) -> bool:
        return self._done.is_set()

    def _open(self) -> None:
        began = time.perf_counter()
        bus: can.BusABC | None = None
        error: str | None = None
        try:
            bus = self._factory()
        except Exception as err:  # every backend failure is an attempt that failed, never raised
            error = " ".join(f"{type(err).__name__}: {err}".split())
        with self._lock:
            self.open_s = time.perf_counter() - began
            if self._abandoned and bus is not None:
                shutdown_quietly(bus)
                bus = None
            self.bus, self.error = bus, error
            self._done.set()

    def wait(self, timeout_s: float) -> bool:
        """Block until the attempt is done or ``timeout_s`` passed; whether it is done. Not for the
        loop (it polls ``done``): for whoever must wait, e.g. a test."""
        return self._done.wait(timeout_s)

    def abandon(self) -> None:
        """The loop no longer wants this bus: shut it down now or as soon as it is open."""
        with self._lock:
            self._abandoned = True
            if self.bus is not None:
                shutdown_quietly(self.bus)
                self.bus = None
