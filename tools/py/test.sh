#!/usr/bin/env bash
# The turtlenav Python tests (py/tests, pytest): builds the wheel (dev profile), installs it into
# the cached test venv, and runs Gymnasium's check_env, the vector env against SyncVectorEnv,
# Policy against trainer-host eval, TensorBoard's reader against metrics.csv, and a pip install
# of the wheel into a fresh venv. Extra arguments go to pytest.
set -euo pipefail
# shellcheck source=../lib.sh
. "$(dirname "${BASH_SOURCE[0]}")/../lib.sh"
cd "$TURTLENAV_ROOT"
log_tag="py-tests"

py=$(python_venv pyvenv-turtlenav py/requirements-test.txt)
wheel=$(tools/py/wheel.sh dev)
"$py" -m pip install -q --disable-pip-version-check --force-reinstall --no-deps "$wheel"
# The workspace's binaries: selecting packages (`-p trainer-host`) resolves their dependencies'
# features apart from the workspace's and builds 18 of them again, tch and rapier2d among them.
cargo build -q --workspace --bins
export TURTLENAV_WHEEL=$wheel TURTLENAV_TRAINER_HOST=$TURTLENAV_ROOT/target/debug/trainer-host
export PYTHONDONTWRITEBYTECODE=1
# From py/tests, so `import turtlenav` finds the installed wheel, not the source tree.
"$py" -m pytest -p no:cacheprovider --color=no -q -rA --rootdir py py/tests "$@"
