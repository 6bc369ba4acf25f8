#!/usr/bin/env bash
# Install everything the tests need on a fresh machine, then run ruff, mypy and the whole test suite:
# on the host (where the vcan-marked tests skip) and, side by side with it, the vcan-marked tests on a
# real kernel vcan0 inside a small VM (tools/vcan_vm.py; natively where vcan0 exists).
# This is the README's test command; .ci/run calls it. Arguments go to the host pytest run.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
    "$PY" -m venv .venv
fi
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
# The vcan tests run in a VM under software emulation, mostly on one core, and the host run mostly
# on the other: started side by side, the whole run takes about the longer of the two, not their sum.
# The VM's output is kept in a file and printed after the host run, so the two do not interleave.
vcan_log=$(mktemp)
.venv/bin/python tools/vcan_vm.py --timeout 2700 >"$vcan_log" 2>&1 &
vcan_pid=$!
trap 'kill "$vcan_pid" 2>/dev/null || true; rm -f "$vcan_log"' EXIT
echo "== pytest (the vcan tests run beside it in the VM)"
status=0
.venv/bin/pytest -q "$@" || status=$?
vcan_status=0
wait "$vcan_pid" || vcan_status=$?
echo "== pytest -m vcan (real SocketCAN vcan0)"
cat "$vcan_log"
if [ "$status" -ne 0 ]; then
    exit "$status"
fi
exit "$vcan_status"
