"""A Linux network interface as sysfs shows it: its folder and its own counters.

``interface_counters(channel)`` reads the interface's counters
(``/sys/class/net/<channel>/statistics``: every frame the interface received, whichever socket
wanted it, and what it dropped), so a run can say how much traffic its receive filters
(``hil_plant.bus.rx_filter``) kept away. ``interface_folder(channel)`` is where they, and the
interface's ``operstate``, are read (``hil_plant.bus.open_bus``).
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["INTERFACE_COUNTERS", "SYSFS_NET", "interface_counters", "interface_folder"]

#: The counters of /sys/class/net/<if>/statistics a run reports (deltas over the run).
INTERFACE_COUNTERS = ("rx_packets", "rx_dropped", "rx_errors", "rx_over_errors", "tx_packets")
SYSFS_NET = Path("/sys/class/net")


def interface_folder(channel: object, root: Path | None = None) -> Path | None:
    """The sysfs folder of network interface ``channel`` (under ``root``, default ``SYSFS_NET``),
    or ``None`` for a channel that cannot name one (a number, a path)."""
    if not isinstance(channel, str) or not channel or "/" in channel or channel.startswith("."):
        return None
    return (root if root is not None else SYSFS_NET) / channel


def interface_counters(channel: object, root: Path | None = None) -> dict[str, int] | None:
    """The interface's counters now (from ``root``, default ``SYSFS_NET``), or ``None`` where there
    is no such interface to read."""
    folder = interface_folder(channel, root)
    if folder is None:
        return None
    folder = folder / "statistics"
    counters: dict[str, int] = {}
    for name in INTERFACE_COUNTERS:
        try:
            counters[name] = int((folder / name).read_text(encoding="ascii").strip())
        except (OSError, ValueError):
            continue
    return counters or None
