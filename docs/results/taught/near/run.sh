#!/usr/bin/env bash
# mix11's recipe at seeds 1-5 (docs/results/taught/README.md, section 4): tools/train-taught.sh's
# command with the berth among walkers (`--teacher-berth 0.25 --berth-around
# everything-near-movers`) and without `--rescue`, two seeds at a time; then the same evaluations
# and seed figures as tools/train-taught.sh (selection: eval seed 2000, 50 a world, LDS-02; table:
# eval seed 1000, 100 a world, paper sensor and LDS-02). Run from the repository root after
# `cargo build --release -p trainer-host`; seed 1 is the development run mix11 (the same command).
#   docs/results/taught/near/run.sh     (OUT=runs/taught-near)
set -euo pipefail
# shellcheck source=tools/lib.sh
. tools/lib.sh
export log_tag=near
out=${OUT:-runs/taught-near}
targets=(static complex dynamic-robotis crowd people drawn general)
recipe=(imitate --scenario general --worlds "$(IFS=,; echo "${targets[*]}")"
  --scans "paper;lds02" --scan lds02 --state motion --lr 0.001
  --rounds 16 --round-episodes 42 --epochs 10
  --teacher-margin 0.05 --teacher-spread 0.5 --critical-weight 4
  --teacher-berth 0.25 --berth-around everything-near-movers)
bin=target/release/trainer-host
mkdir -p "$out"
one() {
  local seed=$1 run=$out/seed-$1
  [[ -f $run/checkpoint.safetensors ]] ||
    "$bin" "${recipe[@]}" --seed "$seed" --out "$run" >"$run.log" 2>&1
  "$bin" export "$run" -o "$run/policy.postcard" >>"$run.log"
  log "seed $seed done"
}
for_each_seed 2 one 1 2 3 4 5
evaluate() { # seed eval_seed episodes scan... -> JSON lines
  local seed=$1 eval_seed=$2 episodes=$3 scan scenario
  shift 3
  for scan in "$@"; do
    for scenario in "${targets[@]}"; do
      "$bin" eval --model "$out/seed-$seed/policy.postcard" --scenario "$scenario" \
        --scan "$scan" --episodes "$episodes" --seed "$eval_seed" --json
    done
  done
}
for seed in 1 2 3 4 5; do evaluate "$seed" 2000 50 lds02; done >"$out/selection.jsonl"
for seed in 1 2 3 4 5; do evaluate "$seed" 1000 100 paper lds02; done >"$out/table.jsonl"
python3 tools/py/seed-choice.py "$out"
