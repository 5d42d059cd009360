#!/usr/bin/env bash
# A generalist taught by the oracle (docs/results/taught/): `trainer-host imitate`, DAgger with
# the oracle as the teacher (docs/SPEC.md section 19), every builtin target world in turn
# (static, complex, dynamic-robotis, crowd, people, drawn, general) seen by the paper's sensor and
# the LDS-02 preset in turn, the state with others' motion. The teacher keeps 5 cm and a berth
# from random walkers that grows with their speed (spread 0.5); states with a doomed move weigh 4
# times; where the student's move is doomed the teacher drives. Every seed of SEEDS is taught (two
# at a time), exported and evaluated, greedy int8, on
#   - selection episodes: eval seed 2000, 50 per target world, LDS-02 preset, the committed
#     seed's choice: the largest sum over those worlds of collision-free share x goals/episode;
#   - the table's episodes: eval seed 1000, 100 per world, paper sensor and LDS-02 preset, for the
#     recipe's seed mean and spread.
# The chosen seed's model, safetensors and config go to models/turtlenav-taught-oracle.* (the
# oracle-taught recipe's model; models/turtlenav-taught.* is docs/results/taught/learned/run.sh's,
# this script with a learned teacher among random walkers); the figures to
# $OUT/selection.csv, $OUT/seeds.csv and $OUT/spread.csv (tools/py/seed-choice.py).
# Resumable by seed: a seed whose run holds its checkpoint is not taught again; a run killed before
# its end (imitate writes its folder when it ends) is taught again from the start.
# TEACHING (default `--rescue`) holds the teaching flags beyond the fixed ones, and MODEL (default
# turtlenav-taught-oracle; empty: none) the models/ name the chosen seed is copied to, so that a variant of
# the recipe (docs/results/taught/near/run.sh) runs through the same seeds, evaluations and choice.
# EXTRA_WORLDS (default none; e.g. `open`) are taught after the target worlds and evaluated on the
# table's episodes, not on the selection's (docs/results/taught/open/run.sh).
#   tools/train-taught.sh            (OUT=runs/taught SEEDS="1 2 3 4 5" JOBS=2)
set -euo pipefail
# shellcheck source=lib.sh
. "$(dirname "${BASH_SOURCE[0]}")/lib.sh"
cd "$TURTLENAV_ROOT"
log_tag=train-taught

out=${OUT:-runs/taught}
read -r -a teaching <<<"${TEACHING---rescue}"
model=${MODEL-turtlenav-taught-oracle}
read -r -a seeds <<<"${SEEDS:-1 2 3 4 5}"
jobs=${JOBS:-2}
read -r -a extra_worlds <<<"${EXTRA_WORLDS:-}"
targets=(static complex dynamic-robotis crowd people drawn general)
taught_worlds=("${targets[@]}" "${extra_worlds[@]}")
recipe=(imitate --scenario general --worlds "$(IFS=,; echo "${taught_worlds[*]}")"
  --scans "paper;lds02" --scan lds02 --state motion --lr 0.001
  --rounds 16 --round-episodes 42 --epochs 10
  --teacher-margin 0.05 --teacher-spread 0.5 --critical-weight 4 "${teaching[@]}")

tools/setup.sh
cargo build --release -p trainer-host
bin=target/release/trainer-host
mkdir -p "$out"

teach_seed() {
  local seed=$1 run=$out/seed-$1
  log "teaching seed $seed (${recipe[*]})"
  if [[ ! -f $run/checkpoint.safetensors ]]; then
    rm -rf "$run"
    "$bin" "${recipe[@]}" --seed "$seed" --out "$run" >"$run.log" 2>&1 ||
      { cat "$run.log" >&2; return 1; }
  fi
  "$bin" export "$run" -o "$run/policy.postcard" >>"$run.log"
  log "seed $seed: $(tail -1 "$run.log")"
}
started=$SECONDS
for_each_seed "$jobs" teach_seed "${seeds[@]}"
log "taught ${#seeds[@]} seeds in $((SECONDS - started)) s"

evaluate() { # seed eval_seed episodes worlds(comma-separated) scan... -> JSON lines
  local seed=$1 eval_seed=$2 episodes=$3 worlds scan
  IFS=, read -r -a worlds <<<"$4"
  shift 4
  for scan in "$@"; do
    for scenario in "${worlds[@]}"; do
      "$bin" eval --model "$out/seed-$seed/policy.postcard" --scenario "$scenario" \
        --scan "$scan" --episodes "$episodes" --seed "$eval_seed" --json
    done
  done
}
selected=$(IFS=,; echo "${targets[*]}")
# A world taught twice (more of its episodes) is tabled once.
tabled=$(printf '%s\n' "${taught_worlds[@]}" | awk '!seen[$0]++' | paste -sd,)
for seed in "${seeds[@]}"; do evaluate "$seed" 2000 50 "$selected" lds02; done >"$out/selection.jsonl"
for seed in "${seeds[@]}"; do evaluate "$seed" 1000 100 "$tabled" paper lds02; done >"$out/table.jsonl"

best=$(python3 tools/py/seed-choice.py "$out")
log "chosen on the selection episodes: seed $best"
[[ -z $model ]] || install_seed_model "$out" "$best" "$model"
