#!/bin/bash
# Issue 12's ablation: trains, exports and evaluates PER-D2MQN with one change at a time.
#
#   docs/results/ablation/run.sh NAME "SCENARIOS" "SEEDS" [trainer-host train flags...]
#   docs/results/ablation/run.sh rs001 "dynamic-robotis crowd dynamic" "1 2 3" --reward-scale 0.01
#
# Each run goes to $ABLATION_OUT/NAME/SCENARIO-sSEED (default runs/ablation): `train` (500
# episodes unless a flag says otherwise), `export`, then 100 greedy int8 episodes of `eval` on
# the run's own scenario with the run's seed (eval.txt). A run with a model is only re-evaluated,
# so a killed call resumes. Two runs at a time (ABLATION_JOBS). table.py makes the table.
set -euo pipefail
[ $# -ge 3 ] || { sed -n 2,12p "$0"; exit 2; }
name=$1 scenarios=$2 seeds=$3
shift 3
root=$(cd "$(dirname "$0")/../../.." && pwd)
trainer=${TRAINER:-$root/target/release/trainer-host}
out=${ABLATION_OUT:-$root/runs/ablation}/$name
[ -x "$trainer" ] || { echo "no $trainer: cargo build --release -p trainer-host" >&2; exit 1; }
mkdir -p "$out"
printf '%s\n' "$*" > "$out/flags.txt"

one() {  # one SCENARIO SEED
  local dir=$out/$1-s$2
  if [ ! -f "$dir/policy.postcard" ]; then
    rm -rf "$dir"
    "$trainer" train -q --scenario "$1" --seed "$2" --out "$dir" "${@:3}"
    "$trainer" export "$dir" -o "$dir/policy.postcard" > /dev/null
  fi
  "$trainer" eval --model "$dir/policy.postcard" --scenario "$1" --episodes 100 --seed "$2" \
    --trajectory - > "$dir/eval.txt"
  echo "$name $1 seed $2: $(grep '^eval/int8' "$dir/eval.txt")"
}
export -f one
export name out trainer
flags=""
[ $# -eq 0 ] || flags=$(printf '%q ' "$@")
# $0 and $1 are the inner shell's (scenario, seed), expanded there, not here.
# shellcheck disable=SC2016
for sc in $scenarios; do for s in $seeds; do echo "$sc $s"; done; done |
  xargs -P "${ABLATION_JOBS:-2}" -L 1 bash -c 'one "$0" "$1" '"$flags"
