#!/usr/bin/env bash
# Benchmark (not a test): CAN bus latency, from `sim-host robot` sending a scan's last segment to
# it receiving the wheel command that answers it, over vcan0 with `firmware-demo` (release builds,
# lock-step clock, scenario static, the model of demo.sh), in the qemu guest where the kernel has
# no vcan. Prints the robot's latency line and the controller's own scan -> command time.
#
#   tools/vcan/bench-latency.sh [EPISODES]     (default 20)
set -euo pipefail
cd "$(dirname "$0")/../.."
episodes=${1:-20}
out=target/vcan-bench
mkdir -p "$out"
cargo build -q --release -p firmware-demo -p sim-host --bins
model=${TURTLENAV_MODEL:-}
if [[ -z $model ]]; then
  if [[ -f runs/default/policy.postcard ]]; then
    model=runs/default/policy.postcard
  else
    model=$out/demo.postcard
    target/release/firmware-demo --write-demo-model "$model" 2>/dev/null
  fi
fi
cat >"$out/run.sh" <<INNER
set -e
target/release/firmware-demo --iface vcan0 --model $model &
fw=\$!
sleep 1
target/release/sim-host robot --iface vcan0 --scenario static --seed 1 --episodes $episodes \
  --clock lock-step | grep -E '^robot/(bus|latency)'
kill -INT \$fw
wait \$fw
INNER
echo "model: $model"
if ip link show vcan0 >/dev/null 2>&1 || { ip link add dev vcan0 type vcan 2>/dev/null && ip link set up vcan0; }; then
  bash "$out/run.sh" 2>&1 | grep -E 'robot/|scan -> command'
else
  tools/vcan/guest.sh --timeout 600 -- bash "$out/run.sh" 2>&1 | grep -E 'robot/|scan -> command|vcan-guest'
fi
