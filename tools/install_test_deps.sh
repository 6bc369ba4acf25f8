#!/usr/bin/env bash
# Install what the host tests of hil_plant need beyond the Python packages: headless Chromium
# (Debian package `chromium`), which tests/test_report_browser.py uses to render the acceptance and
# diagnosis reports as a person sees them.
#
# Idempotent: does nothing (and prints nothing) when everything is already there. Debian/Ubuntu only.
# Exit status: 0 when all is installed, 1 with an "error: ..." line when something could not be.
set -euo pipefail
cd "$(dirname "$0")/.."

log=$(mktemp)
trap 'rm -f "$log"' EXIT

fail() {
    echo "error: install_test_deps: $*" >&2
    exit 1
}

if command -v chromium >/dev/null || command -v chromium-browser >/dev/null; then
    exit 0
fi
command -v apt-get >/dev/null || fail "apt-get not found; install chromium by hand"
[ "$(id -u)" -eq 0 ] || fail "must run as root to install chromium"
echo "install_test_deps: installing chromium with apt-get (about 100 MB; a minute or two on a fresh machine)" >&2
export DEBIAN_FRONTEND=noninteractive
# A fresh machine may carry no package lists at all: refresh once, then install.
if ! apt-get update -qq >"$log" 2>&1; then
    cat "$log" >&2
    fail "apt-get update failed"
fi
if ! apt-get install -y -qq --no-install-recommends chromium >"$log" 2>&1; then
    tail -n 30 "$log" >&2
    fail "apt-get install chromium failed"
fi
command -v chromium >/dev/null || fail "chromium installed, but no chromium on PATH"
echo "install_test_deps: chromium installed in ${SECONDS} s" >&2
