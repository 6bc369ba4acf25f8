"""What went wrong in a run without stopping it: counted, the last one kept (the summary's ``problems``).

Nothing raised in the plant loop stops it. A hook, a peer, a status stream or a frame that fails
is counted here, by where it failed, and the last error is kept as text; every part of the loop
(``hil_plant.runtime.pipeline``, ``link``, ``plant_state``) reports into the same one.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

__all__ = ["LoopProblems"]


class LoopProblems:
    """The problems of one run of the plant loop, counted.

    Attributes
    ----------
    hook_errors : dict[str, int]
        Exceptions raised by each hook of the ``FrameHooks`` (by hook name).
    peer_errors : int
        Exceptions raised by an in-process peer.
    internal_errors : int
        Exceptions in the loop's own frame or in ``notify``: a bug, counted rather than raised.
    non_finite_commands : int
        Commands a hook returned that were not finite numbers (ignored, the held value stays).
    last_error : str or None
        The last problem of any kind, as ``where: Type: message``.
    """

    def __init__(self) -> None:
        self.hook_errors: dict[str, int] = {}
        self.peer_errors = 0
        self.internal_errors = 0
        self.non_finite_commands = 0
        self.last_error: str | None = None

    def call_hook(self, name: str, hook: Callable[..., Any], *args: Any) -> Any:
        """``hook(*args)``, or None (counted under ``name``) if it raises."""
        try:
            return hook(*args)
        except Exception as err:  # a fault layer must never stop the plant
            self.hook_errors[name] = self.hook_errors.get(name, 0) + 1
            self.last_error = f"hook {name}: {type(err).__name__}: {err}"
            return None

    def summary(self, fault_entries: int) -> dict[str, Any]:
        """The summary's ``problems``; ``fault_entries`` (the state machine's) sits among them."""
        return {
            "hook_errors": dict(self.hook_errors),
            "peer_errors": self.peer_errors,
            "internal_errors": self.internal_errors,
            "non_finite_commands": self.non_finite_commands,
            "fault_entries": fault_entries,
            "last_error": self.last_error,
        }
