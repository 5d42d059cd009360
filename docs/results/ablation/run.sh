#!/bin/bash
# The ablation of PER-D2MQN in the moving-obstacle worlds: one `trainer-host compare` call per
# change, the change given as the matrix's base configuration.
#
#   docs/results/ablation/run.sh NAME "SCENARIOS" "SEEDS" [compare flags...]
#   docs/results/ablation/run.sh rs001 "dynamic-robotis crowd dynamic" "1 2 3" --reward-scale 0.01
#
# Into $ABLATION_OUT/NAME (default runs/ablation): compare's run folders, runs.csv and report;
# each run trains (500 episodes unless a flag says otherwise), exports and evaluates 100 greedy
# episodes of the run's own seed. compare resumes a killed call by the run folder's rules. The
# algorithm is PER-D2MQN unless the flags name `--algos`. Two runs at a time (ABLATION_JOBS).
# flags.txt keeps the flags as given, the label of the table's row; table.py makes the table.
set -euo pipefail
[ $# -ge 3 ] || { sed -n 2,12p "$0"; exit 2; }
name=$1 scenarios=$2 seeds=$3
shift 3
root=$(cd "$(dirname "$0")/../../.." && pwd)
trainer=${TRAINER:-$root/target/release/trainer-host}
out=${ABLATION_OUT:-$root/runs/ablation}/$name
[ -x "$trainer" ] || { echo "no $trainer: cargo build --release -p trainer-host" >&2; exit 1; }
algos=(--algos per-d2mqn)
for flag in "$@"; do [ "$flag" != --algos ] || algos=(); done
mkdir -p "$out"
printf '%s\n' "$*" > "$out/flags.txt"
"$trainer" compare "${algos[@]}" --scenarios "${scenarios// /,}" --seeds "${seeds// /,}" \
  --eval-episodes 100 --jobs "${ABLATION_JOBS:-2}" --out "$out" "$@"
