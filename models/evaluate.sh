#!/usr/bin/env bash
# Greedy figures of every committed model in every builtin scenario (models/README.md's table):
# `trainer-host eval`, int8 runtime, 100 episodes of evaluation seed 1000 (episodes that no
# model was selected on: the ablation chose them on evaluation seeds 1-3). One Markdown row per
# model and scenario. Usage: models/evaluate.sh [EPISODES]
set -euo pipefail
cd "$(dirname "$0")/.."
trainer=target/release/trainer-host
[ -x "$trainer" ] || { echo "no $trainer: cargo build --release -p trainer-host" >&2; exit 1; }
episodes=${1:-100}
echo "| model | scenario | collision-free % | goals/episode | completed % (N) | stalled % |"
echo "|---|---|---|---|---|---|"
for model in models/per-d2mqn-*.postcard; do
  for scenario in static dynamic complex dynamic-robotis crowd; do
    line=$("$trainer" eval --model "$model" --scenario "$scenario" --episodes "$episodes" \
      --seed 1000 --trajectory - | grep '^eval/int8')
    # eval/int8: episodes E success_rate S% goals/episode G ... completed(>=N) C% stalled T%
    read -r success goals n completed stalled < <(sed -E \
      's/.*success_rate ([0-9.]+)% goals\/episode ([0-9.]+) .*completed\(>=([0-9]+)\) ([0-9.]+)% stalled ([0-9.]+)%.*/\1 \2 \3 \4 \5/' \
      <<<"$line")
    trained=$(basename "$model" .postcard)
    trained=${trained#per-d2mqn-}
    trained=${trained%-history} # the state-with-motion variant of the same world
    mark=""
    [ "$trained" = "$scenario" ] && mark=" (trained)"
    echo "| $(basename "$model") | $scenario$mark | $success | $goals | $completed ($n) | $stalled |"
  done
done
