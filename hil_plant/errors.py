"""The one exception root of hil_plant.

Exception tree::

    HilPlantError                 everything hil_plant raises on purpose
     +-- InputError               bad input at a boundary: config, scenario, DBC, CSV, CLI, frames
     |    +-- ConfigError         a plant config, scenario or fault script
     |    +-- DataError           a recorded run (CSV) or a measured data file
     |    +-- DbcError            a DBC file or its match with a config
     +-- BusError                 the CAN bus could not be opened or went away

At the CLI an ``InputError`` prints ``error: <where>: <what>`` and exits with status 2. Foreign
errors (yaml, cantools, python-can) are re-raised at the boundary with ``raise ... from err`` so the
message names the file and key path the user must fix.
"""

from __future__ import annotations


class HilPlantError(Exception):
    """Root of every error hil_plant raises on purpose."""


class InputError(HilPlantError):
    """Bad input at a boundary. ``where`` names the file, key path or frame; ``what`` the fault."""

    def __init__(self, where: str, what: str) -> None:
        self.where = where
        self.what = what
        super().__init__(f"{where}: {what}" if where else what)


class ConfigError(InputError):
    """A plant config, scenario, fault script or acceptance plan is wrong."""


class DataError(InputError):
    """A recorded run or measured data file is wrong (missing column, NaN, time not increasing)."""


class DbcError(InputError):
    """A DBC file is wrong, or does not carry what the config maps."""


class BusError(HilPlantError):
    """The CAN bus could not be opened, or it disappeared while running.

    ``advice`` is what to try (lines of shell commands), printed by the CLI after the error; it is
    kept out of the message so that a summary's ``last_open_error`` stays one line.
    """

    def __init__(self, message: str, advice: str = "") -> None:
        super().__init__(message)
        self.advice = advice
