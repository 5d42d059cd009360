#!/usr/bin/env bash
# Builds the `turtlenav` wheel (py/, maturin) and prints its path. Usage: wheel.sh [PROFILE]
#
#   release (default)  what users install and what tools/py/bench.sh measures (target/py)
#   dev                what the tests install (tools/py/test.sh): the workspace's own dev build
#                      directory, so the dependencies `cargo test` built are not built again
#
# Needs the test venv (tools/lib.sh `python_venv`) for maturin and patchelf; PYO3_PYTHON is that
# venv's interpreter, so the module is built for the Python that runs it.
set -euo pipefail
# shellcheck source=../lib.sh
. "$(dirname "${BASH_SOURCE[0]}")/../lib.sh"
cd "$TURTLENAV_ROOT"
profile=${1:-release}
py=$(python_venv pyvenv-turtlenav py/requirements-test.txt)
case $profile in
  release) target=target/py ;;
  dev) target=target ;;
  *) die "unknown profile $profile (release or dev)" ;;
esac
out=$target/wheels/$profile
rm -rf "$out"
# maturin hard-links cargo's library into target/maturin and patchelf rewrites it there (the
# manylinux repair), which also rewrites cargo's copy; a later build would find it already
# patched and fail. Removing it makes cargo link it afresh (seconds).
dir=$profile
[[ $profile == dev ]] && dir=debug
rm -f "$target/$dir/deps/lib_turtlenav.so" "$target/maturin/lib_turtlenav.so"
log "building the $profile wheel into $out"
PATH=$(dirname "$py"):$PATH PYO3_PYTHON=$py CARGO_TARGET_DIR=$target \
  "$(dirname "$py")/maturin" build --quiet --profile "$profile" --strip -m py/Cargo.toml -o "$out" >&2
wheels=("$out"/turtlenav-*.whl)
[[ -f ${wheels[0]} ]] || die "maturin left no wheel in $out"
realpath "${wheels[0]}"
