"""CSV of time series with canonical column names (``time_s`` first), as spreadsheets and pandas read.

Writing goes to a temporary file beside the target and is renamed into place, so an interrupted run
never leaves half a CSV under the final name.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from hil_plant.errors import ConfigError
from hil_plant.models.base import FloatArray


def write_csv(path: str | Path, header: Sequence[str], rows: FloatArray) -> None:
    """Write rows under the header; the numbers keep 10 significant digits."""
    target = Path(path)
    if target.parent and not target.parent.exists():
        raise ConfigError(str(path), f"folder {str(target.parent)!r} does not exist")
    tmp = target.with_name(f".{target.name}.tmp")
    with open(tmp, "w", encoding="utf-8", newline="") as handle:
        handle.write(",".join(header) + "\n")
        np.savetxt(handle, rows, delimiter=",", fmt="%.10g")
    os.replace(tmp, target)
