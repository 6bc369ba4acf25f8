"""Shared pytest configuration for hil_plant's tests.

Tests marked ``vcan`` need a real SocketCAN ``vcan0``. Where it does not exist (the build and CI
machines have no vcan module) they are skipped here with the reason; ``tools/vcan_vm.py`` runs them
inside a small VM whose kernel has vcan, and on a developer's Linux machine they run natively once
vcan0 is up.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import settings

# The suite checks behaviour, not wall-clock speed: hypothesis's per-example deadline would fail a
# test on a loaded CI machine for being slow, so it is off everywhere.
settings.register_profile("hil_plant", deadline=None)
settings.load_profile("hil_plant")

VCAN_SYSFS = Path("/sys/class/net/vcan0")
VCAN_SKIP_REASON = (
    "needs a SocketCAN vcan0 (no /sys/class/net/vcan0): run `.venv/bin/python tools/vcan_vm.py`,"
    " or natively after `sudo modprobe vcan && sudo ip link add dev vcan0 type vcan"
    " && sudo ip link set up vcan0`"
)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Skip vcan-marked tests where vcan0 is missing."""
    if VCAN_SYSFS.exists():
        return
    skip_vcan = pytest.mark.skip(reason=VCAN_SKIP_REASON)
    for item in items:
        if item.get_closest_marker("vcan") is not None:
            item.add_marker(skip_vcan)
