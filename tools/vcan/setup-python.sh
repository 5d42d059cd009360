#!/usr/bin/env bash
# Idempotently creates the Python environment of the bus tests (tests/python/) and prints the path
# of its interpreter: the venv `pyvenv` under $TURTLENAV_CACHE (default ~/.cache/turtlenav)
# holding the pinned versions of tools/vcan/requirements.txt (tools/lib.sh `python_venv`).
set -euo pipefail
# shellcheck source=../lib.sh
. "$(dirname "${BASH_SOURCE[0]}")/../lib.sh"
python_venv pyvenv "$TURTLENAV_ROOT/tools/vcan/requirements.txt"
