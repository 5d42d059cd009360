#!/usr/bin/env bash
# The bus tests (tests/python: pytest + python-can + cantools against firmware-demo and
# `sim-host robot` over vcan0). Builds the binaries on the host, installs the Python packages,
# runs the non-bus evaluation of the closed-loop model here (trainer-host eval: libtorch is slow
# to load under emulation), then runs pytest directly where this kernel has vcan, otherwise in
# the qemu guest of tools/vcan/guest.sh (one boot for the whole suite). Extra arguments go to
# pytest. The closed-loop model: tools/lib.sh `default_model` ($TURTLENAV_MODEL, else
# runs/default/policy.postcard when a training run exported one, else the committed trained model
# models/per-d2mqn-static.postcard).
set -euo pipefail
# shellcheck source=../lib.sh
. "$(dirname "${BASH_SOURCE[0]}")/../lib.sh"
cd "$TURTLENAV_ROOT"
log_tag=bus-tests

py=$(tools/vcan/setup-python.sh)
# The workspace's binaries: selecting packages (`-p trainer-host`) resolves their dependencies'
# features apart from the workspace's and builds 18 of them again, tch and rapier2d among them.
cargo build -q --workspace --bins
out=target/bus-tests
mkdir -p "$out"

TURTLENAV_MODEL=$(default_model)
TURTLENAV_MODEL_KIND=${TURTLENAV_MODEL_KIND:-$(describe_model "$TURTLENAV_MODEL")}
export TURTLENAV_MODEL TURTLENAV_MODEL_KIND
episodes=${TURTLENAV_BUS_EPISODES:-10}
export TURTLENAV_BUS_EPISODES=$episodes TURTLENAV_EVAL_REPORT=$PWD/$out/eval.json \
  TURTLENAV_EVAL_TRAJECTORY=$PWD/$out/eval.csv
# --bus-codec: quantised exactly as the bus quantises, so the bus run must match it step for step.
# --json: the report the tests read (trainer_host::eval::EvalReport).
target/debug/trainer-host eval --model "$TURTLENAV_MODEL" --scenario static --seed 1 --bus-codec \
  --episodes "$episodes" --trajectory "$TURTLENAV_EVAL_TRAJECTORY" --json >"$TURTLENAV_EVAL_REPORT"
log "model: $TURTLENAV_MODEL ($TURTLENAV_MODEL_KIND); non-bus: $(cat "$TURTLENAV_EVAL_REPORT")"
# The second closed loop: the committed model on the state with motion, in its own world.
history_episodes=${TURTLENAV_BUS_HISTORY_EPISODES:-4}
export TURTLENAV_BUS_HISTORY_EPISODES=$history_episodes \
  TURTLENAV_HISTORY_EVAL_REPORT=$PWD/$out/eval-history.json \
  TURTLENAV_HISTORY_EVAL_TRAJECTORY=$PWD/$out/eval-history.csv
target/debug/trainer-host eval --model models/per-d2mqn-dynamic-robotis-history.postcard \
  --scenario dynamic-robotis --seed 1 --bus-codec --episodes "$history_episodes" \
  --trajectory "$TURTLENAV_HISTORY_EVAL_TRAJECTORY" --json >"$TURTLENAV_HISTORY_EVAL_REPORT"
log "history model: $(cat "$TURTLENAV_HISTORY_EVAL_REPORT")"
# The third: the generalist (the state with others' motion) among crowd's walkers, with the
# LDS-02 it was trained with (the robot pools its beams into the bus's 24 ranges).
export TURTLENAV_GENERAL_EVAL_REPORT=$PWD/$out/eval-general.json \
  TURTLENAV_GENERAL_EVAL_TRAJECTORY=$PWD/$out/eval-general.csv
target/debug/trainer-host eval --model models/turtlenav-general.postcard \
  --scenario crowd --scan lds02 --seed 1 --bus-codec --episodes "$history_episodes" \
  --trajectory "$TURTLENAV_GENERAL_EVAL_TRAJECTORY" --json >"$TURTLENAV_GENERAL_EVAL_REPORT"
log "generalist: $(cat "$TURTLENAV_GENERAL_EVAL_REPORT")"

export PYTHONDONTWRITEBYTECODE=1
pytest=("$py" -m pytest -p no:cacheprovider --color=no -q -rA tests/python "$@")

if have_vcan; then
  log "host has vcan0: running directly"
  "${pytest[@]}"
else
  log "no SocketCAN on this kernel: running in the qemu guest"
  # One vCPU: under TCG a wake-up across vCPUs waits for the next 250 Hz tick (4 ms a frame
  # exchange), which made the suite 3x slower (124 s vs 39 s, docs/PERFORMANCE.md).
  export TURTLENAV_GUEST_CPUS=${TURTLENAV_GUEST_CPUS:-1}
  start=$(date +%s%N)
  tools/vcan/guest.sh --timeout "${TURTLENAV_GUEST_TIMEOUT:-900}" -- "${pytest[@]}"
  log "guest run took $(( ($(date +%s%N) - start) / 1000000 )) ms"
fi
