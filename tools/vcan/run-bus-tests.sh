#!/usr/bin/env bash
# The bus tests (tests/python: pytest + python-can + cantools against firmware-demo and
# `sim-host robot` over vcan0). Builds the binaries on the host, installs the Python packages,
# runs the non-bus evaluation of the closed-loop model here (trainer-host eval: libtorch is slow
# to load under emulation), then runs pytest directly where this kernel has vcan, otherwise in
# the qemu guest of tools/vcan/guest.sh (one boot for the whole suite). Extra arguments go to
# pytest. The closed-loop model: $TURTLENAV_MODEL, else runs/default/policy.postcard when a
# training run exported one, else the committed trained model models/per-d2mqn-static.postcard.
set -euo pipefail
cd "$(dirname "$0")/../.."

log() { printf '[bus-tests] %s\n' "$*" >&2; }

py=$(tools/vcan/setup-python.sh)
cargo build -p firmware-demo -p sim-host -p trainer-host --bins
out=target/bus-tests
mkdir -p "$out"

if [[ -n ${TURTLENAV_MODEL:-} ]]; then
  export TURTLENAV_MODEL_KIND=${TURTLENAV_MODEL_KIND:-given}
elif [[ -f runs/default/policy.postcard ]]; then
  export TURTLENAV_MODEL=$PWD/runs/default/policy.postcard TURTLENAV_MODEL_KIND="trained (runs/default)"
else
  # A fresh clone (CI): the committed model that tools/train.sh trained (models/README.md).
  export TURTLENAV_MODEL=$PWD/models/per-d2mqn-static.postcard \
    TURTLENAV_MODEL_KIND="trained (models/per-d2mqn-static.postcard, committed)"
fi
episodes=${TURTLENAV_BUS_EPISODES:-10}
export TURTLENAV_BUS_EPISODES=$episodes TURTLENAV_EVAL_REPORT=$PWD/$out/eval.txt \
  TURTLENAV_EVAL_TRAJECTORY=$PWD/$out/eval.csv
target/debug/trainer-host eval --model "$TURTLENAV_MODEL" --scenario static --seed 1 \
  --episodes "$episodes" --trajectory "$TURTLENAV_EVAL_TRAJECTORY" >"$TURTLENAV_EVAL_REPORT"
log "model: $TURTLENAV_MODEL ($TURTLENAV_MODEL_KIND); non-bus: $(grep '^eval/' "$TURTLENAV_EVAL_REPORT")"

export PYTHONDONTWRITEBYTECODE=1
pytest=("$py" -m pytest -p no:cacheprovider --color=no -q -rA tests/python "$@")

has_vcan() {
  ip link show vcan0 >/dev/null 2>&1 && return 0
  ip link add dev vcan0 type vcan 2>/dev/null && ip link set up vcan0 && return 0
  return 1
}

if has_vcan; then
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
