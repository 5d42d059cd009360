#!/usr/bin/env bash
# Builds the release wheel, installs it into the cached venv and runs tools/py/bench.py (Python
# loop speed, docs/PERFORMANCE.md). Arguments go to bench.py.
set -euo pipefail
# shellcheck source=../lib.sh
. "$(dirname "${BASH_SOURCE[0]}")/../lib.sh"
cd "$TURTLENAV_ROOT"
py=$(python_venv pyvenv-turtlenav py/requirements-test.txt)
"$py" -m pip install -q --disable-pip-version-check --force-reinstall --no-deps "$(tools/py/wheel.sh release)"
cd /tmp && "$py" "$TURTLENAV_ROOT/tools/py/bench.py" "$@"
