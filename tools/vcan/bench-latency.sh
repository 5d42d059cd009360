#!/usr/bin/env bash
# Benchmark (not a test): CAN bus latency, from `sim-host robot` sending a scan's last segment to
# it receiving the wheel command that answers it, over vcan0 with `firmware-demo` (release builds,
# lock-step clock, scenario static, the model of demo.sh: tools/lib.sh `default_model`), in the
# qemu guest where the kernel has no vcan. Prints the robot's latency line and the controller's
# own scan -> command time; the controller's whole log is left in target/vcan-bench/.
#
#   tools/vcan/bench-latency.sh [EPISODES]     (default 20)
set -euo pipefail
# shellcheck source=../lib.sh
. "$(dirname "${BASH_SOURCE[0]}")/../lib.sh"
cd "$TURTLENAV_ROOT"
out=target/vcan-bench

if [[ ${1:-} == --inside ]]; then # on a bus with vcan0 (directly, or in the guest): EPISODES MODEL
  episodes=$2 model=$3 fw_log=$out/firmware.log
  target/release/firmware-demo --iface vcan0 --model "$model" 2>"$fw_log" &
  fw=$!
  at_exit stop_process "$fw"
  wait_for_line "$fw_log" '^firmware-demo: listening' 30 "$fw"
  target/release/sim-host robot --iface vcan0 --scenario static --seed 1 --episodes "$episodes" \
    --clock lock-step | grep -E '^robot/(bus|latency)'
  rc=0
  stop_process "$fw" || rc=$?
  grep -E 'scan -> command' "$fw_log" || true
  exit "$rc"
fi

episodes=${1:-20}
mkdir -p "$out"
cargo build -q --release -p firmware-demo -p sim-host --bins
model=$(default_model)
echo "model: $model ($(describe_model "$model"))"
if have_vcan; then
  "$0" --inside "$episodes" "$model" 2>&1 | grep -E 'robot/|scan -> command|bench-latency'
else
  tools/vcan/guest.sh --timeout 600 -- tools/vcan/bench-latency.sh --inside "$episodes" "$model" \
    2>&1 | grep -E 'robot/|scan -> command|vcan-guest|bench-latency'
fi
