#!/usr/bin/env bash
# Greedy figures of every committed model in every builtin scenario (models/README.md's table):
# `trainer-host eval --json`, int8 runtime, 100 episodes of evaluation seed 1000 (episodes that
# no model was selected on: the ablation chose them on evaluation seeds 1-3). One Markdown row
# per model and scenario, read from eval's JSON report (schema: trainer_host::eval::EvalReport).
# Usage: models/evaluate.sh [EPISODES]   (TRAINER: the trainer-host binary, default the release one)
set -euo pipefail
cd "$(dirname "$0")/.."
trainer=${TRAINER:-target/release/trainer-host}
[ -x "$trainer" ] || { echo "no $trainer: cargo build --release -p trainer-host" >&2; exit 1; }
episodes=${1:-100}
for model in models/per-d2mqn-*.postcard; do
  for scenario in static dynamic complex dynamic-robotis crowd; do
    "$trainer" eval --model "$model" --scenario "$scenario" --episodes "$episodes" --seed 1000 --json
  done
done | python3 -c '
import json, sys
from pathlib import Path

print("| model | scenario | collision-free % | goals/episode | completed % (N) | stalled % |")
print("|---|---|---|---|---|---|")
for line in sys.stdin:
    r = json.loads(line)
    model = Path(r["model"]).name
    trained = model.removesuffix(".postcard").removeprefix("per-d2mqn-")
    trained = trained.removesuffix("-history")  # the state-with-motion variant of the same world
    mark = " (trained)" if trained == r["scenario"] else ""
    print("| %s | %s%s | %.1f | %.2f | %.1f (%d) | %.1f |" % (
        model, r["scenario"], mark, 100 * r["success_rate"], r["goals_per_episode"],
        100 * r["completion_rate"], r["completion_goals"], 100 * r["stall_rate"]))
'
