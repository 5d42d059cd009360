#!/usr/bin/env bash
# The README's main command: set up, train PER-D2MQN on scenario (a) for 500 episodes (resuming
# runs/default if a killed run left it unfinished), export the int8 model, evaluate it.
# Extra arguments go to `train` (e.g. --episodes 50). RUN=runs/NAME picks another run directory.
#
# A run directory is only ever removed when this script created it and training was killed
# before the first checkpoint (nothing to resume): it writes a marker file into a directory it
# creates and removes the marker once training has finished. A directory that it did not create
# is never removed; without a checkpoint, `train` refuses it if it already holds a run.
set -euo pipefail
# shellcheck source=lib.sh
. "$(dirname "${BASH_SOURCE[0]}")/lib.sh"
cd "$TURTLENAV_ROOT"
log_tag=train

run=${RUN:-runs/default}
marker=$run/.started-by-tools-train
tools/setup.sh
cargo build --release -p trainer-host
bin=target/release/trainer-host

resume=()
if [[ -f "$run/checkpoint.safetensors" ]]; then
  resume=(--resume)
  log "$run has a checkpoint: resuming it"
elif [[ -f "$marker" ]]; then
  # This script's run, killed before its first checkpoint: nothing to resume, start it again.
  log "$run (started by this script) has no checkpoint yet: starting it again"
  rm -rf "$run"
elif [[ -e "$run" ]]; then
  log "$run exists without a checkpoint and was not created by this script: left as it is" \
    "(train refuses it if it holds a run; remove it yourself to start again)"
fi
if [[ ! -e "$run" ]]; then
  mkdir -p "$run"
  : >"$marker"
fi
"$bin" train --scenario static --algo per-d2mqn --episodes 500 --seed 1 --out "$run" \
  "${resume[@]}" "$@"
rm -f "$marker"
"$bin" export "$run" -o "$run/policy.postcard"
"$bin" eval --model "$run/policy.postcard" --scenario static --episodes 100
"$bin" plot "$run" -o "$run/curves.png"
