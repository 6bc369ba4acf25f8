"""Closest-name hints for unknown keys and names: "did you mean `J_kgm2`?" rather than a list of 40.

Every reader of a config, scenario, plan, fault script or CLI name asks ``hint`` what to say after
"unknown key" / "unknown name", so a misspelling gets the same answer wherever it is made.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable

__all__ = ["closest", "hint"]

#: difflib's similarity ratio a candidate needs to be offered (its default: 0.6)
CUTOFF = 0.6


def closest(name: str, known: Iterable[str]) -> str | None:
    """The known name most like ``name``, or None when none is close."""
    matches = difflib.get_close_matches(name, sorted(set(known)), n=1, cutoff=CUTOFF)
    return matches[0] if matches else None


def hint(name: str, known: Iterable[str], label: str = "allowed") -> str:
    """``did you mean `x`?`` for a close match, else ``<label>: a, b, c`` (the whole list)."""
    names = sorted(set(known))
    match = closest(name, names)
    if match is not None:
        return f"did you mean `{match}`?"
    return f"{label}: {', '.join(names)}" if names else f"{label}: none"
