"""The shared progress bar's stage form (``hil_plant.progress.Stage``, used by ``hil-plant diagnose``):
one line per stage in a log, redrawn in place on a terminal, nothing when quiet. The bar's own
drawing is tested with the acceptance report (tests/test_acceptance_report.py)."""

from __future__ import annotations

import io

from hil_plant.progress import Stage


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_a_stage_prints_one_line_in_a_log() -> None:
    log = io.StringIO()
    with Stage("screen", 13, stream=log) as bar:
        for _ in range(13):
            bar.advance()
    lines = log.getvalue().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("[########################] 13/13  screen")


def test_a_stage_redraws_in_place_on_a_terminal_and_is_silent_when_quiet() -> None:
    tty = _Tty()
    with Stage("fit", 3, stream=tty) as bar:
        bar.advance()
    text = tty.getvalue()
    assert text.startswith("\r[") and text.endswith("\n") and text.count("\n") == 1
    assert " 3/3  fit" in text.splitlines()[-1].split("\r")[-1]
    quiet = io.StringIO()
    with Stage("fit", 3, quiet=True, stream=quiet) as bar:
        bar.advance()
    assert quiet.getvalue() == ""


def test_a_wait_is_said_at_once_in_a_log_and_above_the_bar_on_a_terminal() -> None:
    from hil_plant.progress import ProgressBar

    log = io.StringIO()
    bar = ProgressBar(log, 4, every_step=False)
    bar.say("campaign: starting a local Dask cluster")
    assert log.getvalue() == "campaign: starting a local Dask cluster\n"  # before any step is done
    bar.update(1, "p1 pass", force=False)
    bar.close()
    assert log.getvalue().splitlines()[-1].startswith("[######------------------]  1/4  p1 pass")
    tty = _Tty()
    bar = ProgressBar(tty, 4)
    bar.update(1, "p1 pass")
    bar.say("waiting")
    # the bar's line is wiped before the message, so the two do not run together
    assert tty.getvalue().endswith("\r" + " " * len(tty.getvalue().split("\r")[1]) + "\rwaiting\n")
