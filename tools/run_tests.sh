#!/usr/bin/env bash
# Install everything the tests need on a fresh machine, then run ruff, mypy and the whole test suite:
# on the host (where the vcan-marked tests skip) and, beside it, the vcan-marked tests on a real
# kernel vcan0 inside a small VM (tools/vcan_vm.py; natively where vcan0 exists).
# This is the README's test command; .ci/run calls it. Arguments go to the host pytest run.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
    "$PY" -m venv .venv
fi
echo "== installing hil_plant and its test dependencies into .venv (pip; a minute or two the first time)" >&2
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -e ".[test]"
# Headless Chromium for the reports' browser tests. In CI a failure here fails the run (and the
# browser tests fail rather than skip there); elsewhere they are reported as skipped instead.
if ! bash tools/install_test_deps.sh; then
    if [ "${CI:-}" = "true" ]; then
        exit 1
    fi
    echo "warning: chromium missing; the report browser tests will be skipped" >&2
fi
# QEMU, a kernel with vcan, busybox, can-utils and virtme-ng for the vcan VM. In CI a failure here
# fails the run; elsewhere (no root, no apt) the vcan tests are reported as skipped instead.
if ! bash tools/install_vm_deps.sh; then
    if [ "${CI:-}" = "true" ]; then
        exit 1
    fi
    echo "warning: vcan VM dependencies missing; the vcan tests will be skipped" >&2
fi
echo "== ruff"
.venv/bin/ruff check .
.venv/bin/ruff format --check .
echo "== mypy"
.venv/bin/mypy
# The vcan tests run in an emulated guest that keeps one of the two cores busy for half an hour,
# while the host suite is one process on the other: they run side by side, and the guest's output
# is printed after the host's.
vm_log=$(mktemp)
.venv/bin/python tools/vcan_vm.py --timeout 3600 >"$vm_log" 2>&1 &
vm_pid=$!
trap 'kill -TERM "$vm_pid" 2>/dev/null; wait "$vm_pid" 2>/dev/null; rm -f "$vm_log"; exit 130' INT TERM
echo "== pytest (the vcan VM boots beside it; the host suite takes about 10 minutes on 2 cores, the VM's tests are printed after it)"
status=0
.venv/bin/pytest -q "$@" || status=$?
vcan_status=0
wait "$vm_pid" || vcan_status=$?
trap - INT TERM
echo "== pytest -m vcan (real SocketCAN vcan0)"
cat "$vm_log"
rm -f "$vm_log"
if [ "$status" -ne 0 ]; then
    exit "$status"
fi
exit "$vcan_status"
