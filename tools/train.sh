#!/usr/bin/env bash
# The README's main command: set up, train PER-D2MQN on scenario (a) for 500 episodes (resuming
# runs/default if a killed run left it unfinished), export the int8 model, evaluate it.
# Extra arguments go to `train` (e.g. --episodes 50). RUN=runs/NAME picks another run directory.
set -euo pipefail
cd "$(dirname "$0")/.."

run=${RUN:-runs/default}
tools/setup.sh
cargo build --release -p trainer-host
bin=target/release/trainer-host

resume=()
if [[ -f "$run/checkpoint.safetensors" ]]; then
  resume=(--resume)
  printf '[train] %s has a checkpoint: resuming it\n' "$run" >&2
elif [[ -e "$run" ]]; then
  # A run killed before its first checkpoint: nothing to resume, start it again.
  printf '[train] %s has no checkpoint yet: starting it again\n' "$run" >&2
  rm -rf "$run"
fi
"$bin" train --scenario static --algo per-d2mqn --episodes 500 --seed 1 --out "$run" \
  "${resume[@]}" "$@"
"$bin" export "$run" -o "$run/policy.postcard"
"$bin" eval --model "$run/policy.postcard" --scenario static --episodes 100
"$bin" plot "$run" -o "$run/curves.png"
