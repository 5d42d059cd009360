#!/usr/bin/env bash
# The README's main command: set up, train PER-D2MQN on scenario (a) for 500 episodes, export the
# int8 model, evaluate it. Extra arguments go to `train` (e.g. --episodes 50). RUN=runs/NAME picks
# another run directory.
#
# `train --resume-if-any` applies the run folder's rules (trainer_host::run): a killed run resumes
# from its last checkpoint, one killed before its first checkpoint starts again, a finished run
# is a no-op, and a folder holding another configuration's run is refused and left as it is.
set -euo pipefail
# shellcheck source=lib.sh
. "$(dirname "${BASH_SOURCE[0]}")/lib.sh"
cd "$TURTLENAV_ROOT"
log_tag=train

run=${RUN:-runs/default}
tools/setup.sh
cargo build --release -p trainer-host
bin=target/release/trainer-host

"$bin" train --scenario static --algo per-d2mqn --episodes 500 --seed 1 --out "$run" \
  --resume-if-any "$@"
"$bin" export "$run" -o "$run/policy.postcard"
"$bin" eval --model "$run/policy.postcard" --scenario static --episodes 100 --json \
  >"$run/eval.json"
"$bin" eval --model "$run/policy.postcard" --scenario static --episodes 100
"$bin" plot "$run" -o "$run/curves.png"
