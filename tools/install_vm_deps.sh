#!/usr/bin/env bash
# Install what tools/vcan_vm.py needs to boot a small VM with a real kernel vcan0 for the
# SocketCAN tests of hil_plant: QEMU, a Debian kernel that ships the vcan module, a static busybox
# for the guest's init, can-utils (candump/cansend as independent CAN peers), and virtme-ng in .venv.
#
# Idempotent: does nothing (and prints nothing) when everything is already there. Debian/Ubuntu only.
# Exit status: 0 when all is installed, 1 with an "error: ..." line when something could not be.
set -euo pipefail
cd "$(dirname "$0")/.."

# The virtme-ng release this recipe was checked with.
VIRTME_NG_SPEC="virtme-ng==1.42"

log=$(mktemp)
trap 'rm -f "$log"' EXIT

fail() {
    echo "error: install_vm_deps: $*" >&2
    exit 1
}

# Debian packages the VM uses from the host's root file system: QEMU, busybox for virtme-ng's init,
# can-utils as CAN peers, and ip/modprobe to create vcan0 inside the guest.
need_apt=()
for pkg in qemu-system-x86 busybox-static can-utils iproute2 kmod; do
    if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q 'ok installed'; then
        need_apt+=("$pkg")
    fi
done

# A kernel image under /boot whose module tree carries vcan.
have_vcan_kernel() {
    local image version
    for image in /boot/vmlinuz-*; do
        [ -e "$image" ] || continue
        version=${image#/boot/vmlinuz-}
        if [ -n "$(find "/lib/modules/$version" -name 'vcan.ko*' -print -quit 2>/dev/null)" ]; then
            return 0
        fi
    done
    return 1
}
if ! have_vcan_kernel; then
    need_apt+=(linux-image-amd64)
fi

if [ "${#need_apt[@]}" -gt 0 ]; then
    command -v apt-get >/dev/null || fail "apt-get not found; install ${need_apt[*]} by hand"
    [ "$(id -u)" -eq 0 ] || fail "must run as root to install ${need_apt[*]}"
    echo "install_vm_deps: installing ${need_apt[*]} with apt-get for the vcan VM" \
        "(a few hundred MB; several minutes on a fresh machine)" >&2
    export DEBIAN_FRONTEND=noninteractive
    # A fresh machine may carry no package lists at all: refresh once, then install.
    if ! apt-get update -qq >"$log" 2>&1; then
        cat "$log" >&2
        fail "apt-get update failed"
    fi
    if ! apt-get install -y -qq --no-install-recommends "${need_apt[@]}" >"$log" 2>&1; then
        tail -n 30 "$log" >&2
        fail "apt-get install ${need_apt[*]} failed"
    fi
    have_vcan_kernel || fail "linux-image-amd64 installed, but no /boot/vmlinuz-* with vcan.ko found"
    echo "install_vm_deps: Debian packages installed in ${SECONDS} s" >&2
fi

# virtme-ng (the `vng` launcher) into the project venv.
[ -x .venv/bin/python ] || fail ".venv/bin/python not found; run tools/run_tests.sh first"
if [ ! -x .venv/bin/vng ]; then
    echo "install_vm_deps: installing virtme-ng into .venv" >&2
    if ! .venv/bin/python -m pip install --quiet --disable-pip-version-check "$VIRTME_NG_SPEC" \
        >"$log" 2>&1; then
        tail -n 30 "$log" >&2
        fail "pip install $VIRTME_NG_SPEC failed"
    fi
    [ -x .venv/bin/vng ] || fail "virtme-ng installed, but .venv/bin/vng is missing"
fi
