#!/usr/bin/env bash
# The bus demo: `firmware-demo` (the policy) and `sim-host robot` (the TurtleBot3 in a scenario)
# talking over vcan0, directly where the kernel has vcan, otherwise in the qemu guest of
# tools/vcan/guest.sh. Writes the trajectory, the candump log, the controller's log and a picture
# to target/vcan-demo/.
#
#   tools/vcan/demo.sh [--model PATH] [--scenario NAME] [--seed S] [--episodes N]
#                      [--clock real-time|lock-step]
#
# Defaults: tools/lib.sh `default_model` ($TURTLENAV_MODEL, else runs/default/policy.postcard if a
# training run exported one, else the committed trained models/per-d2mqn-static.postcard);
# scenario static, seed 1, 1 episode, real time.
set -euo pipefail
# shellcheck source=../lib.sh
. "$(dirname "${BASH_SOURCE[0]}")/../lib.sh"
cd "$TURTLENAV_ROOT"

model="" scenario=static seed=1 episodes=1 clock=real-time inside=0
while (($#)); do
  case $1 in
    --model) model=$2; shift 2 ;;
    --scenario) scenario=$2; shift 2 ;;
    --seed) seed=$2; shift 2 ;;
    --episodes) episodes=$2; shift 2 ;;
    --clock) clock=$2; shift 2 ;;
    --inside) inside=1; shift ;; # already on a bus with vcan0 (used by the guest run)
    *) echo "unknown argument $1" >&2; exit 2 ;;
  esac
done
out=target/vcan-demo
bin=target/${TURTLENAV_PROFILE:-debug} # where the binaries are (cargo's profile directory)

if ((inside)); then
  fw_log=$out/firmware.log
  "$bin/firmware-demo" --iface vcan0 --model "$model" --candump "$out/bus.log" 2>"$fw_log" &
  firmware=$!
  at_exit stop_process "$firmware"
  # Start the robot once the controller listens.
  wait_for_line "$fw_log" '^firmware-demo: listening' 30 "$firmware"
  "$bin/sim-host" robot --iface vcan0 --scenario "$scenario" --seed "$seed" \
    --episodes "$episodes" --clock "$clock" --trajectory "$out/trajectory.csv"
  rc=0
  stop_process "$firmware" || rc=$?
  cat "$fw_log" >&2
  exit "$rc"
fi

mkdir -p "$out"
cargo build -q -p firmware-demo -p sim-host --bins
[[ -n $model ]] || model=$(default_model)
log "model: $model ($(describe_model "$model"))"
args=(--inside --model "$model" --scenario "$scenario" --seed "$seed" --episodes "$episodes" --clock "$clock")
if have_vcan; then
  "$0" "${args[@]}"
else
  tools/vcan/guest.sh --timeout 900 -- tools/vcan/demo.sh "${args[@]}"
fi
"$bin/sim-host" render --scenario "$scenario" --trajectory "$out/trajectory.csv" -o "$out/world.png"
echo "demo: $out/trajectory.csv, $out/bus.log (candump -L), $out/firmware.log, $out/world.png"
