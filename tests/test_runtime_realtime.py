"""Tests of the real-time settings: the report's shape, its reasons, and that restore() undoes them.

These run unprivileged on a laptop and as root in a container alike, so they assert what holds in
both: apply_realtime never raises, every item says granted or why not, and the process's state
(garbage collector first of all) is back as it was after restore().
"""

from __future__ import annotations

import ctypes
import errno
import gc
import json
import os
import sys
from collections.abc import Iterator
from typing import Any

import pytest

from hil_plant.runtime import realtime
from hil_plant.runtime.realtime import (
    ITEM_NAMES,
    RealtimeReport,
    RealtimeRequest,
    apply_realtime,
)

NOTHING = RealtimeRequest(
    sched_fifo=False, lock_memory=False, freeze_gc=False, timer_slack_ns=None, cpu_affinity=None
)


def process_state() -> dict[str, Any]:
    """What apply_realtime may change and restore() must put back."""
    state: dict[str, Any] = {"gc_enabled": gc.isenabled(), "gc_frozen": gc.get_freeze_count()}
    if hasattr(os, "sched_getscheduler"):
        state["policy"] = os.sched_getscheduler(0)
        state["priority"] = os.sched_getparam(0).sched_priority
    if hasattr(os, "sched_getaffinity"):
        state["affinity"] = frozenset(os.sched_getaffinity(0))
    libc = realtime._load_libc()
    if libc is not None:
        state["timer_slack_ns"] = realtime._prctl(libc, realtime._PR_GET_TIMERSLACK)
    state["locked_kib"] = realtime._locked_memory_kib()
    return state


@pytest.fixture
def applied() -> Iterator[list[RealtimeReport]]:
    """Collects reports and restores each even when the test fails, so no setting leaks."""
    reports: list[RealtimeReport] = []
    yield reports
    for report in reports:
        report.restore()


def assert_shape(report: RealtimeReport) -> None:
    assert tuple(item.name for item in report.items) == ITEM_NAMES
    for item in report.items:
        assert isinstance(item.requested, bool)
        assert isinstance(item.granted, bool)
        assert isinstance(item.detail, str) and item.detail
        assert not item.granted or item.requested
    summary = report.summary()
    assert summary.startswith("realtime: ")
    assert "\n" not in summary
    assert json.loads(json.dumps(report.as_dict())).keys() == set(ITEM_NAMES)


def test_default_request_reports_every_item_and_restores_the_process(
    applied: list[RealtimeReport],
) -> None:
    before = process_state()
    report = apply_realtime()
    applied.append(report)
    assert_shape(report)
    assert report.granted(realtime.GC)
    assert not gc.isenabled()
    assert report.item(realtime.CPU_AFFINITY).detail == "not requested"
    report.restore()
    assert process_state() == before


def test_nothing_requested_changes_nothing(applied: list[RealtimeReport]) -> None:
    before = process_state()
    report = apply_realtime(NOTHING)
    applied.append(report)
    assert_shape(report)
    assert all(item.detail == "not requested" for item in report.items)
    assert report.all_granted
    assert process_state() == before


def test_restore_is_idempotent(applied: list[RealtimeReport]) -> None:
    gc_was_enabled = gc.isenabled()
    report = apply_realtime(RealtimeRequest(sched_fifo=False, lock_memory=False))
    applied.append(report)
    report.restore()
    report.restore()
    assert gc.isenabled() == gc_was_enabled


def test_priority_out_of_range_is_refused_with_the_range(applied: list[RealtimeReport]) -> None:
    report = apply_realtime(RealtimeRequest(fifo_priority=1000, lock_memory=False, freeze_gc=False))
    applied.append(report)
    fifo = report.item(realtime.SCHED_FIFO)
    assert not fifo.granted
    if hasattr(os, "sched_setscheduler"):
        assert "outside" in fifo.detail
    assert not report.all_granted


def test_permission_refusal_names_errno_and_how_to_get_it(
    monkeypatch: pytest.MonkeyPatch, applied: list[RealtimeReport]
) -> None:
    if not hasattr(os, "sched_setscheduler"):
        pytest.skip("no sched_setscheduler on this platform")

    def refuse(pid: int, policy: int, param: object) -> None:
        raise PermissionError(errno.EPERM, "Operation not permitted")

    monkeypatch.setattr(realtime.os, "sched_setscheduler", refuse)
    report = apply_realtime(RealtimeRequest(lock_memory=False, freeze_gc=False))
    applied.append(report)
    fifo = report.item(realtime.SCHED_FIFO)
    assert not fifo.granted
    assert fifo.describe().startswith("SCHED_FIFO: not permitted (EPERM)")
    assert "CAP_SYS_NICE" in fifo.detail


class RefusingLibc:
    """A C library that refuses mlockall with ENOMEM, as an unprivileged process sees it."""

    def __init__(self) -> None:
        self.calls: list[str] = []

    def mlockall(self, flags: int) -> int:
        self.calls.append("mlockall")
        ctypes.set_errno(errno.ENOMEM)
        return -1

    def munlockall(self) -> int:
        self.calls.append("munlockall")
        return 0

    def prctl(self, option: ctypes.c_int, *args: ctypes.c_ulong) -> int:
        self.calls.append(f"prctl {option.value}")
        return 50_000 if option.value == realtime._PR_GET_TIMERSLACK else 0


def test_memory_lock_refusal_is_reported_and_not_undone(
    monkeypatch: pytest.MonkeyPatch, applied: list[RealtimeReport]
) -> None:
    libc = RefusingLibc()
    monkeypatch.setattr(realtime, "_load_libc", lambda: libc)
    report = apply_realtime(RealtimeRequest(sched_fifo=False, freeze_gc=False))
    applied.append(report)
    lock = report.item(realtime.MLOCKALL)
    assert not lock.granted
    assert "(ENOMEM)" in lock.detail
    assert "ulimit -l" in lock.detail
    slack = report.item(realtime.TIMER_SLACK)
    assert slack.granted
    assert "was 50000 ns" in slack.detail
    report.restore()
    assert "munlockall" not in libc.calls
    # The previous slack is put back on restore.
    assert libc.calls.count(f"prctl {realtime._PR_SET_TIMERSLACK}") == 2


def test_without_a_c_library_the_libc_items_are_unavailable(
    monkeypatch: pytest.MonkeyPatch, applied: list[RealtimeReport]
) -> None:
    monkeypatch.setattr(realtime, "_load_libc", lambda: None)
    report = apply_realtime(RealtimeRequest(sched_fifo=False, freeze_gc=False))
    applied.append(report)
    assert report.item(realtime.MLOCKALL).detail == "not available on this platform"
    assert report.item(realtime.TIMER_SLACK).detail == "not available on this platform"


def test_an_unexpected_failure_is_reported_not_raised(
    monkeypatch: pytest.MonkeyPatch, applied: list[RealtimeReport]
) -> None:
    gc_was_enabled = gc.isenabled()

    def broken_freeze() -> None:
        raise RuntimeError("interpreter says no")

    monkeypatch.setattr(realtime.gc, "freeze", broken_freeze)
    report = apply_realtime(RealtimeRequest(sched_fifo=False, lock_memory=False))
    applied.append(report)
    item = report.item(realtime.GC)
    assert not item.granted
    assert "RuntimeError" in item.detail
    # The items after the failure were still tried.
    assert report.item(realtime.TIMER_SLACK).detail != "not requested"
    report.restore()
    assert gc.isenabled() == gc_was_enabled


def test_invalid_slack_and_empty_cpu_set_are_refused(applied: list[RealtimeReport]) -> None:
    report = apply_realtime(
        RealtimeRequest(
            sched_fifo=False,
            lock_memory=False,
            freeze_gc=False,
            timer_slack_ns=0,
            cpu_affinity=frozenset(),
        )
    )
    applied.append(report)
    assert not report.granted(realtime.TIMER_SLACK)
    assert not report.granted(realtime.CPU_AFFINITY)


@pytest.mark.skipif(not hasattr(os, "sched_getaffinity"), reason="no CPU affinity here")
def test_cpu_affinity_is_pinned_and_restored(applied: list[RealtimeReport]) -> None:
    before = frozenset(os.sched_getaffinity(0))
    one_cpu = frozenset({min(before)})
    report = apply_realtime(
        RealtimeRequest(
            sched_fifo=False,
            lock_memory=False,
            freeze_gc=False,
            timer_slack_ns=None,
            cpu_affinity=one_cpu,
        )
    )
    applied.append(report)
    affinity = report.item(realtime.CPU_AFFINITY)
    if affinity.granted:
        assert frozenset(os.sched_getaffinity(0)) == one_cpu
    report.restore()
    assert frozenset(os.sched_getaffinity(0)) == before


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="Linux reasons")
def test_os_error_reason_text() -> None:
    reason = realtime._os_error_reason(OSError(errno.EPERM, "x"), realtime.SCHED_FIFO)
    assert reason.startswith("not permitted (EPERM); ")
    assert realtime._os_error_reason(OSError(errno.EINVAL, "x"), realtime.GC) == ("invalid argument (EINVAL)")
