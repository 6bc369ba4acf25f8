"""Where the files that ship with hil_plant are: the plant configs and the DBC.

They live beside the package at the repository root (``configs/``, ``dbc/``; README, Layout), and a
wheel installs them under ``<prefix>/share/hil_plant/`` with the same relative layout
(``[tool.setuptools.data-files]`` in pyproject.toml), so a config's relative paths (an acceptance
plan's ``../faults/x.yaml``) hold in both. ``shipped_dir`` looks, in this order, in:

1. the source tree this package runs from (a checkout or an editable install, what CI uses): the
   folder beside ``hil_plant/`` when a ``pyproject.toml`` is there too;
2. ``sys.prefix/share/hil_plant`` (``pip install .`` or a wheel into a venv or the system);
3. ``site.USER_BASE/share/hil_plant`` (``pip install --user``).

When none has the folder the error says where it looked:
``error: configs: shipped folder not found (looked in ...): reinstall hil_plant or pass a path``.
"""

from __future__ import annotations

import site
import sys
from pathlib import Path
from typing import Literal

from hil_plant.errors import ConfigError, DbcError, InputError

ShippedKind = Literal["configs", "dbc"]
#: The shipped folders, and the error class that reports a missing one.
SHIPPED_KINDS: dict[str, type[InputError]] = {"configs": ConfigError, "dbc": DbcError}
#: Below an install prefix: ``<prefix>/share/hil_plant/<kind>``.
DATA_SUBDIR = Path("share") / "hil_plant"


def source_root() -> Path | None:
    """The source tree's root when this package runs from one (a ``pyproject.toml`` beside it)."""
    root = Path(__file__).resolve().parent.parent
    return root if (root / "pyproject.toml").is_file() else None


def candidate_dirs(kind: ShippedKind) -> list[Path]:
    """Where ``kind`` may be, in the order ``shipped_dir`` tries them."""
    if kind not in SHIPPED_KINDS:
        raise ValueError(f"unknown shipped folder {kind!r} (one of {', '.join(SHIPPED_KINDS)})")
    candidates: list[Path] = []
    root = source_root()
    if root is not None:
        candidates.append(root / kind)
    prefixes = [sys.prefix]
    user_base = site.USER_BASE  # None only where the user site is off for good
    if user_base:
        prefixes.append(user_base)
    for prefix in prefixes:
        path = Path(prefix) / DATA_SUBDIR / kind
        if path not in candidates:
            candidates.append(path)
    return candidates


def shipped_dir(kind: ShippedKind) -> Path:
    """The shipped ``configs`` or ``dbc`` folder; ``ConfigError``/``DbcError`` when none is found."""
    candidates = candidate_dirs(kind)
    for path in candidates:
        if path.is_dir():
            return path
    looked = ", ".join(str(path) for path in candidates)
    raise SHIPPED_KINDS[kind](
        kind, f"shipped folder not found (looked in {looked}): reinstall hil_plant or pass a path"
    )


def shipped_file(kind: ShippedKind, *parts: str) -> Path:
    """A file in a shipped folder: ``shipped_file("configs", "faults", "hst_combined.yaml")``.

    The path is returned whether or not the file exists; its loader reports a missing one.
    """
    return shipped_dir(kind).joinpath(*parts)
