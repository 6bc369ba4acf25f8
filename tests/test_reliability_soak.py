"""Soak in simulated time: ``HIL_SOAK_S`` seconds of plant time (default 3600: the hour) of the hst
plant closed by the reference controller on a virtual bus, with the logs written, through
``tools/soak.py``. Plant time and frame count agree, resident memory grows by less than 5 MB after
warm-up, no frame is lost between the nodes, and the summary carries every statistic.

The hour is 3.6 M frames at 60-95 us of CPU each on the 2-vCPU build machines: 5-7 min alone,
about 10 min when the machine is shared with other work; ``HIL_SOAK_S=600`` runs ten minutes."""

from __future__ import annotations

import importlib.util
import itertools
import os
from pathlib import Path
from types import ModuleType

import pytest

SOAK_S = float(os.environ.get("HIL_SOAK_S", "3600"))


def _soak_tool() -> ModuleType:
    path = Path(__file__).resolve().parents[1] / "tools" / "soak.py"
    spec = importlib.util.spec_from_file_location("hil_plant_soak_tool", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_simulated_soak(tmp_path: Path) -> None:
    tool = _soak_tool()
    warm_up_s = min(tool.WARM_UP_S, SOAK_S / 4)
    result = tool.soak(
        SOAK_S, simulated_time=True, log_dir=str(tmp_path), rss_every_s=10.0, warm_up_s=warm_up_s
    )
    assert result["frames"] == round(SOAK_S * 1000)
    assert result["plant_time_s"] == pytest.approx(SOAK_S)
    assert result["frames_vs_plant_time_ok"]
    assert result["rss_growth_MB"] < 5.0, result
    assert result["frames_lost"] == 0, result
    assert result["controller_sent"] == result["plant_received"] + result["in_flight_to_plant"]
    assert result["plant_sent"] == result["controller_received"]
    assert result["internal_errors"] == 0
    assert result["state"] == "Running"
    for key in ("timing", "bus", "supervision", "problems", "final", "plant_time_s", "frames"):
        assert key in result["summary_keys"]
    assert (tmp_path / "summary.json").exists()
    # one window per 5 min of plant time, the last one partial, and every frame in one of them
    windows = result["windows"]
    assert len(windows) == -(-round(SOAK_S) // 300)
    assert sum(w["frames"] for w in windows) == result["frames"]
    assert windows[0]["from_s"] == 0.0 and windows[-1]["to_s"] == pytest.approx(SOAK_S)
    assert all(a["to_s"] == b["from_s"] for a, b in itertools.pairwise(windows))
