#!/bin/bash
# run.sh NAME CPU [VAR=value ...]   CPU: native | a qemu-x86_64 -cpu model
# Runs: trainer-host train --scenario static --algo per-d2mqn --episodes $EP --seed 1 --out r/NAME
set -u
cd /tmp/xcpu
name=$1 cpu=$2; shift 2
EP=${EP:-6}
export LD_LIBRARY_PATH=$HOME/.cache/turtlenav/torch-2.15.0/torch/lib
out=r/$name; rm -rf "$out"; mkdir -p r
if [[ $cpu == native ]]; then pre=(); else pre=(qemu-x86_64 -cpu "$cpu"); fi
start=$(date +%s.%N)
env "$@" "${pre[@]}" ./trainer-host train --scenario static --algo per-d2mqn --episodes "$EP" --seed 1 --out "$out" -q 2> >(grep -v 'TCG doesn' >&2)
rc=$?
end=$(date +%s.%N)
printf '%s cpu=%s env=[%s] ep=%s rc=%s wall=%.1fs\n' "$name" "$cpu" "$*" "$EP" "$rc" "$(echo "$end - $start" | bc)" | tee -a runs.log
