#!/usr/bin/env bash
# Idempotently creates the Python environment of the bus tests (tests/python/) and prints the path
# of its interpreter: a venv under $TURTLENAV_CACHE (default ~/.cache/turtlenav) holding the pinned
# versions of tools/vcan/requirements.txt. Fast when they are already in place.
set -euo pipefail
# shellcheck source=../lib.sh
. "$(dirname "${BASH_SOURCE[0]}")/../lib.sh"
venv=${TURTLENAV_CACHE:-$HOME/.cache/turtlenav}/pyvenv
req=$TURTLENAV_ROOT/tools/vcan/requirements.txt
if [[ ! -x $venv/bin/python ]]; then
  python3 -m venv "$venv" >&2
fi
stamp=$venv/.requirements.sha256
want=$(sha256sum "$req" | cut -d' ' -f1)
if [[ ! -f $stamp || $(cat "$stamp") != "$want" ]]; then
  log "installing $(tr '\n' ' ' <"$req")into $venv"
  "$venv/bin/python" -m pip install -q --disable-pip-version-check -r "$req" >&2
  echo "$want" >"$stamp"
fi
echo "$venv/bin/python"
