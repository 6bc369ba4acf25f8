#!/usr/bin/env python3
"""Run hil_plant's vcan-marked tests against a real kernel SocketCAN ``vcan0``.

The build and CI machines have no vcan module and no AF_CAN, so the SocketCAN tests (python-can's
``socketcan`` interface, can-utils' candump/cansend as independent peers of the emulator) cannot
run on the host. This tool boots a small VM with virtme-ng (``vng``): a Debian kernel that ships
the vcan module, software emulation (QEMU TCG; a KVM guest hangs at boot on these machines), the
host's root file system read-only and one writable folder for results. Inside the guest it creates
``vcan0`` and runs ``.venv/bin/python -m pytest -m vcan [PYTEST_ARGS]`` in the project root, once
for all vcan-marked tests, since a boot costs 20-35 s. Without extra pytest arguments the host
first collects which test files hold vcan-marked tests and the guest is given just those: importing
every test module inside the emulated guest costs more than the tests themselves.

Where ``/sys/class/net/vcan0`` already exists (a developer's Linux machine after
``modprobe vcan && ip link add dev vcan0 type vcan && ip link set up vcan0``), it runs the same
pytest command natively and boots nothing.

Usage::

    .venv/bin/python tools/vcan_vm.py                  # every vcan-marked test
    .venv/bin/python tools/vcan_vm.py -- -k cansend -v # extra pytest arguments after --

Exit status: pytest's own exit status when the tests ran (natively or in the guest). When the VM
cannot be started (qemu, kernel, busybox, can-utils or vng missing; boot failure; time-out before
the tests began): 1 with an ``error: vcan VM: <what>`` line if the environment has CI=true,
otherwise 0 with a ``skipped: vcan VM: <why>`` line, so that a developer without QEMU is not
blocked. A time-out once the tests have started is a test failure, never a skip.
``tools/install_vm_deps.sh`` installs what the VM needs on Debian.
"""

from __future__ import annotations

import argparse
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
VCAN_SYSFS = Path("/sys/class/net/vcan0")
DEFAULT_TIMEOUT_S = 900.0
# Room left for the guest's shutdown and for reading results once the guest's own pytest
# time-out has fired, so that a hanging test still leaves its output behind.
GUEST_SHUTDOWN_MARGIN_S = 90.0
EXIT_VM_ERROR = 1
PYTEST_NO_TESTS_COLLECTED = 5
# Exit status of coreutils' timeout when the guest's own pytest limit fired.
GUEST_TIMEOUT_EXIT = 124
COLLECT_TIMEOUT_S = 300.0
LOG_TAIL_LINES = 40


class VmUnavailableError(Exception):
    """The VM could not be started or gave no result; the message says why."""


class VmTestsTimedOutError(Exception):
    """The guest started the tests but they did not finish in time."""


@dataclass(frozen=True)
class VmTools:
    """Host programs and files the VM needs."""

    vng: Path
    kernel_image: Path
    kernel_version: str


@dataclass(frozen=True)
class GuestResult:
    """What the guest left in the writable folder."""

    pytest_exit_code: int
    pytest_output: str
    boot_s: float | None
    pytest_s: float | None


def in_ci() -> bool:
    """True where the environment says this is a CI run (CI=true, as most CI systems set)."""
    return os.environ.get("CI", "").strip().lower() in {"true", "1", "yes"}


def project_python() -> Path:
    """The project venv's interpreter, or this interpreter where the venv is missing."""
    venv_python = REPO_ROOT / ".venv" / "bin" / "python"
    return venv_python if venv_python.exists() else Path(sys.executable)


def pytest_command(pytest_args: Sequence[str]) -> list[str]:
    """The pytest command line that selects every vcan-marked test."""
    return [str(project_python()), "-m", "pytest", "-m", "vcan", *pytest_args]


def preselect_vcan_files() -> list[str] | None:
    """Test files that hold vcan-marked tests, collected on the (fast) host.

    Collecting the whole suite inside the emulated guest imports every test module there, which
    costs far more than the tests themselves; the guest is given just these files. None where
    host collection fails: the guest then collects everything and reports the error itself.
    """
    command = [*pytest_command([]), "--collect-only", "-q", "-p", "no:cacheprovider"]
    try:
        completed = subprocess.run(
            command,
            cwd=REPO_ROOT,
            capture_output=True,
            text=True,
            timeout=COLLECT_TIMEOUT_S,
            check=False,
        )
    except (OSError, subprocess.TimeoutExpired):
        return None
    if completed.returncode == PYTEST_NO_TESTS_COLLECTED:
        return []
    if completed.returncode != 0:
        return None
    files: dict[str, None] = {}
    for line in completed.stdout.splitlines():
        if "::" in line:
            files.setdefault(line.split("::", 1)[0].strip(), None)
    return list(files) or None


def _version_key(version: str) -> list[tuple[int, int | str]]:
    """Sort key for kernel versions: numeric parts compare as numbers ("6.10" > "6.9")."""
    return [(0, int(part)) if part.isdigit() else (1, part) for part in re.split(r"[.\-+_]", version)]


def has_vcan_module(kernel_version: str) -> bool:
    """True if the host's module tree for this kernel version carries vcan.ko (any compression)."""
    modules_dir = Path("/lib/modules") / kernel_version
    return modules_dir.is_dir() and any(modules_dir.rglob("vcan.ko*"))


def find_kernel(explicit: Path | None) -> tuple[Path, str]:
    """The kernel image to boot and its version: the newest /boot/vmlinuz-* that has vcan."""
    if explicit is not None:
        if not explicit.is_file():
            raise VmUnavailableError(f"kernel image {explicit} not found")
        version = explicit.name.removeprefix("vmlinuz-")
        if not has_vcan_module(version):
            raise VmUnavailableError(f"no vcan.ko under /lib/modules/{version} for {explicit}")
        return explicit, version
    candidates = []
    for image in Path("/boot").glob("vmlinuz-*"):
        version = image.name.removeprefix("vmlinuz-")
        if image.is_file() and has_vcan_module(version):
            candidates.append((version, image))
    if not candidates:
        raise VmUnavailableError(
            "no kernel with the vcan module (/boot/vmlinuz-<v> and /lib/modules/<v>/.../vcan.ko);"
            " run tools/install_vm_deps.sh"
        )
    version, image = max(candidates, key=lambda item: _version_key(item[0]))
    return image, version


def find_tools(kernel: Path | None) -> VmTools:
    """Check every host prerequisite of the VM and say which one is missing."""
    venv_vng = REPO_ROOT / ".venv" / "bin" / "vng"
    found_vng = str(venv_vng) if venv_vng.exists() else shutil.which("vng")
    if found_vng is None:
        raise VmUnavailableError("vng (virtme-ng) not found; run tools/install_vm_deps.sh")
    for program, package in (
        ("qemu-system-x86_64", "qemu-system-x86"),
        ("busybox", "busybox-static"),
        ("candump", "can-utils"),
        ("cansend", "can-utils"),
    ):
        if shutil.which(program) is None:
            raise VmUnavailableError(
                f"{program} not found (Debian package {package}); run tools/install_vm_deps.sh"
            )
    image, version = find_kernel(kernel)
    return VmTools(vng=Path(found_vng), kernel_image=image, kernel_version=version)


def guest_script(results_dir: Path, pytest_args: Sequence[str], pytest_timeout_s: float) -> str:
    """The shell script the guest runs: create vcan0, run pytest, leave everything in files.

    The guest's stdout can be lost, so every result goes to a file in the writable folder; the
    exit code is written last, through a rename, so its presence means pytest has finished.
    """
    out = shlex.quote(str(results_dir))
    root = shlex.quote(str(REPO_ROOT))
    # The project tree is read-only in the guest: no cache, no bytecode, state in the results dir.
    command = shlex.join([*pytest_command(pytest_args), "-p", "no:cacheprovider"])
    return f"""#!/bin/sh
# hil_plant vcan test run inside the guest (generated by tools/vcan_vm.py)
out={out}
exec 2>>"$out/guest_stderr.log"
read -r uptime_s _ </proc/uptime
echo "$uptime_s" >"$out/t_script_start"
cd {root} || {{ echo "cannot enter the project root {root}" >"$out/setup_error"; exit 1; }}
if ! {{ modprobe vcan && ip link add dev vcan0 type vcan && ip link set up vcan0; }} \\
        >"$out/setup.log" 2>&1; then
    echo "creating vcan0 failed: $(cat "$out/setup.log")" >"$out/setup_error"
    exit 1
fi
export PYTHONDONTWRITEBYTECODE=1 HYPOTHESIS_STORAGE_DIRECTORY="$out/hypothesis"
# python-can imports its MF4 support, and with it asammdf and pandas, at `import can` wherever the
# mf4 extra is installed. Under software emulation that is most of every process's start (`import
# can` took 88 s with it and 28 s without, in one guest), and no vcan test writes MF4: the guest's
# processes see asammdf as absent.
mkdir -p "$out/site/asammdf"
echo 'raise ImportError("asammdf is left out of the vcan guest (tools/vcan_vm.py)")' \
    >"$out/site/asammdf/__init__.py"
export PYTHONPATH="$out/site${{PYTHONPATH:+:$PYTHONPATH}}"
# numba's compiled plants, warmed on the host for a generic CPU: compiling them under software
# emulation takes minutes per process
export NUMBA_CACHE_DIR="$out/numba_cache" NUMBA_CPU_NAME=generic
read -r uptime_s _ </proc/uptime
echo "$uptime_s" >"$out/t_pytest_start"
timeout -k 10 {int(pytest_timeout_s)} {command} >"$out/pytest.log" 2>&1
echo $? >"$out/pytest_rc.tmp"
read -r uptime_s _ </proc/uptime
echo "$uptime_s" >"$out/t_pytest_end"
mv "$out/pytest_rc.tmp" "$out/pytest_rc"
"""


# Every compiled entry of every rig: the frame step, the batch loop (simulate, acceptance) and the
# readings. One the host leaves out, the guest compiles itself: a single function took 12 minutes
# under software emulation on a loaded machine.
WARM_UP_CODE = (
    "import numpy as np\n"
    "from hil_plant.rigs import get_rig, rig_names\n"
    "from hil_plant.solver.simulate import Solver\n"
    "for name in rig_names():\n"
    "    model = get_rig(name).model\n"
    "    solver = Solver(model, model.params_type())\n"
    "    x = np.asarray(model.state_scales, dtype=np.float64).copy()\n"
    "    u = np.asarray(model.input_defaults, dtype=np.float64)\n"
    "    solver.readings(x, u)\n"
    "    solver.run(x, np.tile(u, (2, 1)))\n"
)


def warm_numba_cache(results_dir: Path) -> None:
    """Byte-compile the project, and compile the plants on the host into a cache the guest reads
    (same paths, generic CPU).

    numba keys its cache on the CPU it compiled for; the emulated guest's CPU differs from the host's,
    so both compile for the generic x86-64 target. A failure here only costs the guest time.
    """
    env = dict(os.environ, NUMBA_CACHE_DIR=str(results_dir / "numba_cache"), NUMBA_CPU_NAME="generic")
    try:
        # The tree is read-only in the guest, so a module without its bytecode is compiled again in
        # every process that imports it, under emulation. What cannot be compiled is left as it is:
        # a stray file must not cost the plants their warm cache.
        subprocess.run(
            [str(project_python()), "-m", "compileall", "-q", "hil_plant", "tools"],
            cwd=REPO_ROOT,
            check=False,
            capture_output=True,
            timeout=600,
        )
        subprocess.run(
            [str(project_python()), "-c", WARM_UP_CODE],
            cwd=REPO_ROOT,
            env=env,
            check=True,
            capture_output=True,
            timeout=600,
        )
    except (OSError, subprocess.SubprocessError) as err:
        print(f"vcan VM: warming the caches failed ({err}); the guest compiles itself", file=sys.stderr)


def guest_pytest_timeout_s(timeout_s: float) -> float:
    """The guest's own limit on pytest: what the overall limit leaves after boot and shutdown."""
    return max(60.0, timeout_s - GUEST_SHUTDOWN_MARGIN_S)


def _read_float(path: Path) -> float | None:
    try:
        return float(path.read_text().strip())
    except (OSError, ValueError):
        return None


def _tail(path: Path, lines: int = LOG_TAIL_LINES) -> str:
    try:
        text = path.read_text(errors="replace")
    except OSError:
        return ""
    return "\n".join(text.splitlines()[-lines:])


def _stop_process_group(process: subprocess.Popen[bytes]) -> None:
    """End vng and the QEMU it started: SIGTERM to the whole group, SIGKILL if it lingers."""
    for sig, grace_s in ((signal.SIGTERM, 10.0), (signal.SIGKILL, 10.0)):
        try:
            os.killpg(process.pid, sig)
        except ProcessLookupError:
            return
        try:
            process.wait(timeout=grace_s)
            return
        except subprocess.TimeoutExpired:
            continue


def boot_and_test(
    tools: VmTools,
    results_dir: Path,
    pytest_args: Sequence[str],
    timeout_s: float,
    memory: str,
    cpus: int,
) -> GuestResult:
    """Boot the guest once, run the vcan tests there and collect what it wrote."""
    pytest_timeout_s = guest_pytest_timeout_s(timeout_s)
    warm_numba_cache(results_dir)
    script = results_dir / "guest.sh"
    script.write_text(guest_script(results_dir, pytest_args, pytest_timeout_s))
    script.chmod(0o755)
    command = [
        str(tools.vng),
        "--run",
        str(tools.kernel_image),
        "--disable-kvm",
        "--user",
        "root",
        "--memory",
        memory,
        "--cpus",
        str(cpus),
        f"--rwdir={results_dir}",
        # An explicit mount: a checkout under a folder the guest mounts as tmpfs (e.g. /var/tmp)
        # would otherwise be invisible there.
        f"--rodir={REPO_ROOT}",
        "--cwd",
        str(REPO_ROOT),
        "--exec",
        str(script),
    ]
    env = dict(os.environ)
    # vng starts virtme-run from PATH: it sits beside vng in the venv.
    env["PATH"] = f"{tools.vng.parent}{os.pathsep}{env.get('PATH', os.defpath)}"
    vng_log = results_dir / "vng.log"
    started = time.monotonic()
    with vng_log.open("wb") as log:
        process = subprocess.Popen(
            command,
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=subprocess.STDOUT,
            env=env,
            cwd=REPO_ROOT,
            start_new_session=True,
        )
        try:
            vng_exit_code: int | None = process.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            vng_exit_code = None
        except BaseException:
            _stop_process_group(process)
            raise
        finally:
            if process.poll() is None:
                _stop_process_group(process)
    wall_s = time.monotonic() - started

    rc_file = results_dir / "pytest_rc"
    if rc_file.exists():
        t_start = _read_float(results_dir / "t_script_start")
        t_pytest_start = _read_float(results_dir / "t_pytest_start")
        t_pytest_end = _read_float(results_dir / "t_pytest_end")
        pytest_s = (
            t_pytest_end - t_pytest_start if t_pytest_start is not None and t_pytest_end is not None else None
        )
        boot_s = wall_s - pytest_s if pytest_s is not None else None
        print(
            f"vcan VM: kernel {tools.kernel_version}, guest kernel up after"
            f" {t_start if t_start is not None else float('nan'):.1f} s,"
            f" boot+shutdown {boot_s if boot_s is not None else float('nan'):.1f} s,"
            f" pytest {pytest_s if pytest_s is not None else float('nan'):.1f} s,"
            f" total {wall_s:.1f} s (QEMU TCG, {cpus} vCPU, {memory})",
            file=sys.stderr,
        )
        return GuestResult(
            pytest_exit_code=int(rc_file.read_text().strip()),
            pytest_output=(results_dir / "pytest.log").read_text(errors="replace"),
            boot_s=boot_s,
            pytest_s=pytest_s,
        )

    setup_error = results_dir / "setup_error"
    if setup_error.exists():
        raise VmUnavailableError(setup_error.read_text(errors="replace").strip())
    if (results_dir / "t_pytest_start").exists():
        partial = _tail(results_dir / "pytest.log")
        raise VmTestsTimedOutError(
            f"the vcan tests started in the guest but gave no exit status within {timeout_s:.0f} s"
            f"; last pytest output:\n{partial}"
        )
    if vng_exit_code is None:
        what = f"the guest did not reach its test script within {timeout_s:.0f} s"
    elif (results_dir / "t_script_start").exists():
        what = f"the guest stopped before pytest started (vng exit status {vng_exit_code})"
    else:
        what = f"boot failed (vng exit status {vng_exit_code})"
    log_tail = _tail(vng_log)
    raise VmUnavailableError(f"{what}\n{log_tail}" if log_tail else what)


def run_native(pytest_args: Sequence[str], timeout_s: float) -> int:
    """vcan0 exists on this machine: run the vcan tests here, within the same time limit."""
    print("vcan VM: vcan0 exists on this machine; running the vcan tests natively", file=sys.stderr)
    process = subprocess.Popen(pytest_command(pytest_args), cwd=REPO_ROOT, start_new_session=True)
    try:
        return process.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        print(
            f"error: vcan VM: the vcan tests did not finish within {timeout_s:.0f} s",
            file=sys.stderr,
        )
        return EXIT_VM_ERROR
    finally:
        if process.poll() is None:
            _stop_process_group(process)


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """The command line: VM knobs, then pytest arguments after ``--``."""
    parser = argparse.ArgumentParser(
        description="Run the vcan-marked tests on a real SocketCAN vcan0, in a VM if needed.",
        epilog="Exit status: pytest's; 0 with 'skipped:' or, with CI=true, 1 with 'error:'"
        " when the VM cannot start.",
    )
    parser.add_argument(
        "--timeout",
        type=float,
        default=DEFAULT_TIMEOUT_S,
        metavar="S",
        help=f"limit for boot and tests together, seconds (default {DEFAULT_TIMEOUT_S:.0f})",
    )
    parser.add_argument("--memory", default="1G", help="guest memory (default 1G)")
    parser.add_argument("--cpus", type=int, default=2, help="guest vCPUs (default 2)")
    parser.add_argument("--kernel", type=Path, default=None, help="kernel image (default: newest with vcan)")
    parser.add_argument(
        "--force-vm", action="store_true", help="boot the VM even where vcan0 exists natively"
    )
    parser.add_argument(
        "--keep", action="store_true", help="keep the guest's results folder and print its path"
    )
    parser.add_argument("pytest_args", nargs="*", help="extra pytest arguments (after --)")
    args = parser.parse_args(argv)
    if args.timeout <= 0:
        parser.error("--timeout must be positive")
    if args.cpus < 1:
        parser.error("--cpus must be at least 1")
    return args


def _exit_on_sigterm(signum: int, frame: object) -> None:
    raise SystemExit(128 + signum)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the vcan tests natively or in the VM; return the exit status described above."""
    args = parse_args(argv)
    # Stopped from outside (the test command's own clean-up when the host suite is interrupted):
    # unwind, so that the guest's QEMU, in a session of its own, is stopped and not left running.
    signal.signal(signal.SIGTERM, _exit_on_sigterm)
    pytest_args: list[str] = list(args.pytest_args)
    if VCAN_SYSFS.exists() and not args.force_vm:
        return run_native(pytest_args, args.timeout)

    results_dir = Path(tempfile.mkdtemp(prefix="hil_plant_vcan_"))
    try:
        tools = find_tools(args.kernel)
        if not pytest_args:
            files = preselect_vcan_files()
            if files == []:
                print("vcan VM: no vcan-marked tests collected; nothing to run", file=sys.stderr)
                return 0
            pytest_args = files or []
        print(
            f"vcan VM: booting {tools.kernel_image} (software emulation; this takes a while)",
            file=sys.stderr,
        )
        result = boot_and_test(tools, results_dir, pytest_args, args.timeout, args.memory, args.cpus)
    except VmTestsTimedOutError as err:
        print(f"error: vcan VM: {err}", file=sys.stderr)
        return EXIT_VM_ERROR
    except VmUnavailableError as err:
        if in_ci():
            print(f"error: vcan VM: {err}", file=sys.stderr)
            return EXIT_VM_ERROR
        print(f"skipped: vcan VM: {err}", file=sys.stderr)
        return 0
    finally:
        if args.keep:
            print(f"vcan VM: results kept in {results_dir}", file=sys.stderr)
        else:
            shutil.rmtree(results_dir, ignore_errors=True)

    sys.stdout.write(result.pytest_output)
    sys.stdout.flush()
    if result.pytest_exit_code == GUEST_TIMEOUT_EXIT:
        limit_s = guest_pytest_timeout_s(args.timeout)
        print(
            f"error: vcan VM: the vcan tests did not finish within {limit_s:.0f} s in the guest",
            file=sys.stderr,
        )
    return result.pytest_exit_code


if __name__ == "__main__":
    sys.exit(main())
