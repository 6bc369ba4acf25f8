"""Real-time settings of the process that runs the plant loop, each reported granted or not.

What each setting buys, measured on a 2 vCPU VM at 1 kHz (see the design notes): the median lateness
of ``time.sleep`` falls from about 100 us to 58 us with a 1 ns timer slack, to 42 us with SCHED_FIFO
and to 26 us with SCHED_FIFO and the garbage collector off; the tail falls further still.

- SCHED_FIFO (``os.sched_setscheduler``): the loop preempts every normal task when its timer fires.
  Needs root, CAP_SYS_NICE or an rtprio limit (``ulimit -r``). Linux applies it to the calling
  thread; threads started afterwards inherit it, so apply it in the loop's thread before starting
  others. The kernel's RT throttling (``/proc/sys/kernel/sched_rt_runtime_us``, 95 % by default)
  keeps a runaway FIFO loop from locking up the machine.
- mlockall(MCL_CURRENT | MCL_FUTURE) through libc: no page fault on a page swapped out or not yet
  touched. Needs CAP_IPC_LOCK or a memlock limit (``ulimit -l``) above the process size.
- ``gc.freeze()`` then ``gc.disable()``: no collector pause of several milliseconds in the middle
  of a frame. The hot path allocates no cycles, so reference counting frees everything it uses.
- ``prctl(PR_SET_TIMERSLACK, 1)``: the kernel may otherwise defer the wake-up by 50 us to batch
  timers.
- CPU affinity (optional): pin the loop to an isolated core.

:func:`apply_realtime` never raises: the loop runs either way, and the report says what it got.
``RealtimeReport.restore()`` undoes what was granted (the garbage collector first of all), which
tests and a benchmark that compares settings in one process rely on.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import errno
import gc
import os
import sys
from dataclasses import dataclass, field
from typing import Any

__all__ = ["RealtimeItem", "RealtimeReport", "RealtimeRequest", "apply_realtime"]

# Linux constants (include/uapi/linux/prctl.h, asm-generic/mman-common.h). MCL_* differ on alpha,
# powerpc and sparc; hil_plant targets x86-64 and arm64 benches.
_PR_SET_TIMERSLACK = 29
_PR_GET_TIMERSLACK = 30
_MCL_CURRENT = 1
_MCL_FUTURE = 2

# Names of the report's items, in the order they are applied.
SCHED_FIFO = "SCHED_FIFO"
MLOCKALL = "mlockall"
GC = "gc"
TIMER_SLACK = "timer slack"
CPU_AFFINITY = "CPU affinity"
ITEM_NAMES: tuple[str, ...] = (SCHED_FIFO, MLOCKALL, GC, TIMER_SLACK, CPU_AFFINITY)

# A hint per setting for the common refusal, so the user reads how to get it, not only that it
# failed.
_PERMISSION_HINTS: dict[str, str] = {
    SCHED_FIFO: "needs root, CAP_SYS_NICE or an rtprio limit (ulimit -r)",
    MLOCKALL: "needs CAP_IPC_LOCK or a memlock limit above the process size (ulimit -l)",
}


@dataclass(frozen=True)
class RealtimeRequest:
    """Which real-time settings to ask for.

    ``fifo_priority`` 80 sits above ordinary RT work but below the kernel's own priority-99 threads
    (watchdog, migration). ``timer_slack_ns`` None leaves the slack as it is. ``cpu_affinity`` None
    leaves the CPU set as it is; otherwise the set of CPU numbers to pin the process to.
    """

    sched_fifo: bool = True
    fifo_priority: int = 80
    lock_memory: bool = True
    freeze_gc: bool = True
    timer_slack_ns: int | None = 1
    cpu_affinity: frozenset[int] | None = None


@dataclass(frozen=True)
class RealtimeItem:
    """One setting: whether it was asked for, whether it was granted, and what happened."""

    name: str
    requested: bool
    granted: bool
    detail: str

    def describe(self) -> str:
        return f"{self.name}: {self.detail}"


def _os_error_reason(err: OSError, name: str) -> str:
    """``not permitted (EPERM)``-style text for an OSError, plus how to get the setting."""
    code = err.errno
    if code is None:
        return str(err)
    code_name = errno.errorcode.get(code, str(code))
    text = {
        errno.EPERM: "not permitted",
        errno.EACCES: "not permitted",
        errno.ENOMEM: "over the memory lock limit",
        errno.EINVAL: "invalid argument",
        errno.ENOSYS: "not supported by the kernel",
    }.get(code, os.strerror(code).lower())
    reason = f"{text} ({code_name})"
    hint = _PERMISSION_HINTS.get(name)
    if hint and code in (errno.EPERM, errno.EACCES, errno.ENOMEM):
        reason += f"; {hint}"
    return reason


def _load_libc() -> ctypes.CDLL | None:
    """The C library with errno capture, or None where there is none to call (not Linux)."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        return ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
    except OSError:
        return None


def _prctl(libc: ctypes.CDLL, option: int, arg2: int = 0) -> int:
    """prctl(2) with every argument as an unsigned long, as the kernel reads them: a plain int would
    go through the variadic call as 32 bits and leave the upper half of the register undefined."""
    unused = ctypes.c_ulong(0)
    result: int = libc.prctl(ctypes.c_int(option), ctypes.c_ulong(arg2), unused, unused, unused)
    return result


def _locked_memory_kib() -> int | None:
    """VmLck of this process in KiB, None where /proc is unavailable."""
    try:
        with open("/proc/self/status", encoding="ascii") as status:
            for line in status:
                if line.startswith("VmLck:"):
                    return int(line.split()[1])
    except (OSError, ValueError, IndexError):
        return None
    return None


@dataclass
class RealtimeReport:
    """What :func:`apply_realtime` got, and what :meth:`restore` needs to undo it."""

    items: tuple[RealtimeItem, ...]
    # Saved state for restore(); not part of the report's content.
    _saved_sched: tuple[int, int] | None = field(default=None, repr=False)
    _saved_affinity: frozenset[int] | None = field(default=None, repr=False)
    _saved_gc_enabled: bool | None = field(default=None, repr=False)
    _unfreeze_gc: bool = field(default=False, repr=False)
    _saved_timer_slack_ns: int | None = field(default=None, repr=False)
    _unlock_memory: bool = field(default=False, repr=False)
    _restored: bool = field(default=False, repr=False)

    def item(self, name: str) -> RealtimeItem:
        for candidate in self.items:
            if candidate.name == name:
                return candidate
        raise KeyError(name)

    def granted(self, name: str) -> bool:
        return self.item(name).granted

    @property
    def all_granted(self) -> bool:
        """True when every requested setting was granted."""
        return all(item.granted for item in self.items if item.requested)

    def summary(self) -> str:
        """One human-readable line, e.g. for the start of ``hil-plant run --realtime``."""
        return "realtime: " + "; ".join(item.describe() for item in self.items)

    def as_dict(self) -> dict[str, Any]:
        return {
            item.name: {"requested": item.requested, "granted": item.granted, "detail": item.detail}
            for item in self.items
        }

    def restore(self) -> None:
        """Undo the granted settings: scheduler, CPU set, gc, timer slack, memory lock.

        Idempotent and never raises: a setting that cannot be put back stays as it is.
        """
        if self._restored:
            return
        self._restored = True
        if self._saved_gc_enabled is not None:
            if self._unfreeze_gc:
                gc.unfreeze()
            if self._saved_gc_enabled:
                gc.enable()
        if self._saved_sched is not None:
            policy, priority = self._saved_sched
            with contextlib.suppress(OSError, AttributeError):
                os.sched_setscheduler(0, policy, os.sched_param(priority))
        if self._saved_affinity is not None:
            with contextlib.suppress(OSError, AttributeError):
                os.sched_setaffinity(0, self._saved_affinity)
        libc = _load_libc() if self._saved_timer_slack_ns or self._unlock_memory else None
        if libc is not None:
            if self._saved_timer_slack_ns:
                _prctl(libc, _PR_SET_TIMERSLACK, self._saved_timer_slack_ns)
            if self._unlock_memory:
                libc.munlockall()


def _apply_sched_fifo(request: RealtimeRequest, state: dict[str, Any]) -> RealtimeItem:
    if not request.sched_fifo:
        return RealtimeItem(SCHED_FIFO, False, False, "not requested")
    if not hasattr(os, "sched_setscheduler") or not hasattr(os, "SCHED_FIFO"):
        return RealtimeItem(SCHED_FIFO, True, False, "not available on this platform")
    priority = request.fifo_priority
    try:
        low = os.sched_get_priority_min(os.SCHED_FIFO)
        high = os.sched_get_priority_max(os.SCHED_FIFO)
        if not low <= priority <= high:
            return RealtimeItem(SCHED_FIFO, True, False, f"priority {priority} outside {low}..{high}")
        saved = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except OSError as err:
        return RealtimeItem(SCHED_FIFO, True, False, _os_error_reason(err, SCHED_FIFO))
    state["_saved_sched"] = saved
    return RealtimeItem(SCHED_FIFO, True, True, f"granted, priority {priority}")


def _apply_mlockall(
    request: RealtimeRequest, libc: ctypes.CDLL | None, state: dict[str, Any]
) -> RealtimeItem:
    if not request.lock_memory:
        return RealtimeItem(MLOCKALL, False, False, "not requested")
    if libc is None:
        return RealtimeItem(MLOCKALL, True, False, "not available on this platform")
    # Memory already locked by someone else (a launcher, an earlier call) is theirs to unlock.
    locked_before_kib = _locked_memory_kib()
    if libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) != 0:
        code = ctypes.get_errno()
        return RealtimeItem(MLOCKALL, True, False, _os_error_reason(OSError(code, ""), MLOCKALL))
    state["_unlock_memory"] = locked_before_kib == 0
    locked_kib = _locked_memory_kib()
    detail = "granted" if locked_kib is None else f"granted, {locked_kib / 1024:.0f} MiB locked"
    return RealtimeItem(MLOCKALL, True, True, detail)


def _apply_gc(request: RealtimeRequest, state: dict[str, Any]) -> RealtimeItem:
    if not request.freeze_gc:
        return RealtimeItem(GC, False, False, "not requested")
    state["_saved_gc_enabled"] = gc.isenabled()
    state["_unfreeze_gc"] = gc.get_freeze_count() == 0
    # Freeze first: everything alive now (modules, the model, the DBC) leaves the collector's view,
    # so even an explicit collection later costs little.
    gc.freeze()
    gc.disable()
    return RealtimeItem(GC, True, True, f"frozen ({gc.get_freeze_count()} objects) and disabled")


def _apply_timer_slack(
    request: RealtimeRequest, libc: ctypes.CDLL | None, state: dict[str, Any]
) -> RealtimeItem:
    slack_ns = request.timer_slack_ns
    if slack_ns is None:
        return RealtimeItem(TIMER_SLACK, False, False, "not requested")
    if slack_ns < 1:
        # 0 would not mean "no slack": prctl resets the slack to the thread's default on 0.
        return RealtimeItem(TIMER_SLACK, True, False, f"{slack_ns} ns is not a slack (min 1 ns)")
    if libc is None:
        return RealtimeItem(TIMER_SLACK, True, False, "not available on this platform")
    previous_ns = _prctl(libc, _PR_GET_TIMERSLACK)
    if previous_ns == 0:
        # Recent kernels (seen on 6.18) give SCHED_FIFO/RR tasks no slack at all and ignore
        # PR_SET_TIMERSLACK for them, so once SCHED_FIFO is granted there is nothing left to lower.
        return RealtimeItem(TIMER_SLACK, True, True, "0 ns already (no slack for a real-time task)")
    if previous_ns < 0:
        code = ctypes.get_errno()
        return RealtimeItem(TIMER_SLACK, True, False, _os_error_reason(OSError(code, ""), TIMER_SLACK))
    if _prctl(libc, _PR_SET_TIMERSLACK, slack_ns) != 0:
        code = ctypes.get_errno()
        return RealtimeItem(TIMER_SLACK, True, False, _os_error_reason(OSError(code, ""), TIMER_SLACK))
    state["_saved_timer_slack_ns"] = previous_ns
    return RealtimeItem(TIMER_SLACK, True, True, f"granted, {slack_ns} ns (was {previous_ns} ns)")


def _apply_affinity(request: RealtimeRequest, state: dict[str, Any]) -> RealtimeItem:
    cpus = request.cpu_affinity
    if cpus is None:
        return RealtimeItem(CPU_AFFINITY, False, False, "not requested")
    if not hasattr(os, "sched_setaffinity"):
        return RealtimeItem(CPU_AFFINITY, True, False, "not available on this platform")
    if not cpus:
        return RealtimeItem(CPU_AFFINITY, True, False, "empty CPU set")
    try:
        saved = frozenset(os.sched_getaffinity(0))
        os.sched_setaffinity(0, cpus)
    except OSError as err:
        return RealtimeItem(CPU_AFFINITY, True, False, _os_error_reason(err, CPU_AFFINITY))
    state["_saved_affinity"] = saved
    cpu_list = ",".join(str(cpu) for cpu in sorted(cpus))
    return RealtimeItem(CPU_AFFINITY, True, True, f"granted, CPUs {cpu_list}")


def apply_realtime(request: RealtimeRequest | None = None) -> RealtimeReport:
    """Ask for each real-time setting of ``request`` (default: all but CPU affinity).

    Never raises: a refused or unavailable setting is reported with its reason and the rest are
    still tried. Call ``restore()`` on the report to undo what was granted.
    """
    if request is None:
        request = RealtimeRequest()
    state: dict[str, Any] = {}
    libc = _load_libc() if request.lock_memory or request.timer_slack_ns is not None else None
    items: list[RealtimeItem] = []
    # Each step guarded on its own: one unexpected failure (an odd platform, a broken libc) must not
    # cost the other settings, and the loop must start regardless.
    steps = (
        (SCHED_FIFO, lambda: _apply_sched_fifo(request, state)),
        (MLOCKALL, lambda: _apply_mlockall(request, libc, state)),
        (GC, lambda: _apply_gc(request, state)),
        (TIMER_SLACK, lambda: _apply_timer_slack(request, libc, state)),
        (CPU_AFFINITY, lambda: _apply_affinity(request, state)),
    )
    for name, step in steps:
        try:
            items.append(step())
        except Exception as err:  # never raise: report it instead
            items.append(RealtimeItem(name, True, False, f"failed: {type(err).__name__}: {err}"))
    return RealtimeReport(tuple(items), **state)
