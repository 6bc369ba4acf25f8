#!/usr/bin/env bash
# Install hil_plant into .venv and run its main job on the embedded default: the hst plant on a
# python-can virtual bus, closed by the in-process reference controller. No CAN hardware, no vcan.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
    "$PY" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -e .
exec .venv/bin/hil-plant run "$@"
