#!/usr/bin/env bash
# Idempotently creates the Python environment of the Stable-Baselines3 peer learner
# (tools/peer/sb3_dqn.py) and prints the path of its interpreter: a venv under $TURTLENAV_CACHE
# (default ~/.cache/turtlenav) named sb3venv, holding tools/peer/requirements.txt and the turtlenav
# wheel. Fast when all is in place. Usage: setup.sh [WHEEL]
#
# torch is not downloaded again: the venv sees the torch 2.15.0 of tools/setup-libtorch.sh (a
# `pip --target` folder) through a .pth file, and the requirements are installed with --no-deps
# (all of them are pinned there), so pip never reaches for torch's own CUDA dependencies list.
# The wheel: WHEEL, else $TURTLENAV_WHEEL, else a release build of py/ (tools/py/wheel.sh: maturin,
# CARGO_TARGET_DIR=target/py); reinstalled whenever its contents change.
set -euo pipefail
# shellcheck source=../lib.sh
. "$(dirname "${BASH_SOURCE[0]}")/../lib.sh"
cache=${TURTLENAV_CACHE:-$HOME/.cache/turtlenav}
venv=$cache/sb3venv
req=$TURTLENAV_ROOT/tools/peer/requirements.txt
torch_dir=$cache/torch-2.15.0

[[ -f $torch_dir/.complete ]] || "$TURTLENAV_ROOT/tools/setup-libtorch.sh" >&2
[[ -x $venv/bin/python ]] || python3 -m venv "$venv" >&2
site=$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
# Before any pip call: with torch visible, SB3's torch requirement is already met.
echo "$torch_dir" >"$site/turtlenav-torch.pth"

stamp=$venv/.requirements.sha256
want=$(sha256sum "$req" | cut -d' ' -f1)
if [[ ! -f $stamp || $(cat "$stamp") != "$want" ]]; then
  log "installing tools/peer/requirements.txt into $venv (2.5 GB of CUDA libraries the first time)"
  "$venv/bin/python" -m pip install -q --disable-pip-version-check --no-deps -r "$req" >&2
  echo "$want" >"$stamp"
fi

wheel=${1:-${TURTLENAV_WHEEL:-}}
[[ -n $wheel ]] || wheel=$("$TURTLENAV_ROOT/tools/py/wheel.sh" release)
[[ -f $wheel ]] || die "no wheel at $wheel"
wheel_stamp=$venv/.turtlenav-wheel.sha256
want=$(sha256sum "$wheel" | cut -d' ' -f1)
if [[ ! -f $wheel_stamp || $(cat "$wheel_stamp") != "$want" ]]; then
  log "installing $(basename "$wheel") into $venv"
  "$venv/bin/python" -m pip install -q --disable-pip-version-check --no-deps --force-reinstall \
    "$wheel" >&2
  echo "$want" >"$wheel_stamp"
fi
echo "$venv/bin/python"
