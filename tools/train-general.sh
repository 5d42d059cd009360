#!/usr/bin/env bash
# The generalist (docs/results/generalist/): PER-D2MQN on `general` (worlds drawn anew
# each episode with walls, boxes, cylinders, orbiters, random walkers and pedestrians), the LDS-02
# sensor preset, the state with others' motion, the paper's rewards (unscaled: `--reward-scale
# 0.01`, the ablation's best flag in the moving worlds, gave more goals and more collisions here,
# docs/results/generalist/README.md); every seed of SEEDS trained (two at a time, one libtorch
# thread each), exported and evaluated, greedy int8 with the LDS-02 preset, on
#   - selection episodes: eval seed 2000, 50 per target world (static, complex, dynamic-robotis,
#     crowd, people), the committed seed's choice: the largest sum over those worlds of
#     collision-free share x goals per episode;
#   - the table's episodes: eval seed 1000, 100 per world, for the recipe's seed mean and spread.
# The chosen seed's model, safetensors and config go to models/turtlenav-general.*; the
# figures to $OUT/selection.csv, $OUT/seeds.csv and $OUT/spread.csv (tools/py/seed-choice.py).
# Resumable: every run goes through `train --resume-if-any`, so a killed call picks up where it
# stopped; a finished run is not trained again. TRAINING (default none) holds training flags
# beyond the recipe's, and MODEL (default turtlenav-general; empty: none) the models/ name the
# chosen seed is copied to, so that a variant (docs/results/generalist/shaped/run.sh) runs
# through the same seeds, evaluations and choice. EPISODES may list stages ("5000 7500"): each
# run is trained to the first, then resumed to each next one (its PER beta schedule annealed
# over the first stage), and evaluated once at the end; the timing file holds the last stage's.
#   tools/train-general.sh            (OUT=runs/general SEEDS="1 2 3" EPISODES=5000 JOBS=2)
set -euo pipefail
# shellcheck source=lib.sh
. "$(dirname "${BASH_SOURCE[0]}")/lib.sh"
cd "$TURTLENAV_ROOT"
log_tag=train-general

out=${OUT:-runs/general}
read -r -a seeds <<<"${SEEDS:-1 2 3}"
read -r -a stages <<<"${EPISODES:-5000}"
jobs=${JOBS:-2}
read -r -a training <<<"${TRAINING:-}"
model=${MODEL-turtlenav-general}
recipe=(--scenario general --scan lds02 --state motion --algo per-d2mqn "${training[@]}")
targets=(static complex dynamic-robotis crowd people)

tools/setup.sh
cargo build --release -p trainer-host
bin=target/release/trainer-host
mkdir -p "$out"

train_seed() {
  local seed=$1 run=$out/seed-$1 episodes
  : >"$run.log"
  for episodes in "${stages[@]}"; do
    log "training seed $seed (${recipe[*]} --episodes $episodes)"
    "$bin" train "${recipe[@]}" --episodes "$episodes" --seed "$seed" --out "$run" \
      --resume-if-any -q --timing "$run.timing.json" >>"$run.log" 2>&1 ||
      { cat "$run.log" >&2; return 1; }
  done
  "$bin" export "$run" -o "$run/policy.postcard" >>"$run.log"
  log "seed $seed: $(tail -2 "$run.log" | head -1)"
}
started=$SECONDS
for_each_seed "$jobs" train_seed "${seeds[@]}"
log "trained ${#seeds[@]} seeds in $((SECONDS - started)) s"

evaluate() { # seed eval_seed episodes -> JSON lines
  for scenario in "${targets[@]}"; do
    "$bin" eval --model "$out/seed-$1/policy.postcard" --scenario "$scenario" --scan lds02 \
      --episodes "$3" --seed "$2" --json
  done
}
for seed in "${seeds[@]}"; do evaluate "$seed" 2000 50; done >"$out/selection.jsonl"
for seed in "${seeds[@]}"; do evaluate "$seed" 1000 100; done >"$out/table.jsonl"

best=$(python3 tools/py/seed-choice.py "$out")
log "chosen on the selection episodes: seed $best"
[[ -z $model ]] || install_seed_model "$out" "$best" "$model"
