#!/usr/bin/env bash
# Greedy figures of every committed model (models/README.md's table): `trainer-host eval --json`,
# int8 runtime, 100 episodes of evaluation seed 1000 (episodes that no model was selected on: the
# ablation chose them on evaluation seeds 1-3, the generalist's seed was chosen on seed 2000).
# The specialists (per-d2mqn-*) in the five worlds (the paper's three, dynamic-robotis and crowd)
# with the paper's sensor; the generalist (turtlenav-general, PER-D2MQN) and the students taught
# by the oracle and the generalist (turtlenav-taught) and by the oracle alone
# (turtlenav-taught-oracle) in every builtin with the paper's sensor and the LDS-01 and
# LDS-02 presets. One Markdown row per model, scenario and sensor, read
# from eval's JSON report (schema: trainer_host::eval::EvalReport); EVAL_JSONL=FILE keeps the
# reports themselves.
# Usage: models/evaluate.sh [EPISODES]   (TRAINER: the trainer-host binary, default the release one)
set -euo pipefail
cd "$(dirname "$0")/.."
trainer=${TRAINER:-target/release/trainer-host}
[ -x "$trainer" ] || { echo "no $trainer: cargo build --release -p trainer-host" >&2; exit 1; }
episodes=${1:-100}
eval_one() {
  "$trainer" eval --model "$1" --scenario "$2" --scan "$3" --episodes "$episodes" --seed 1000 --json
}
{
  for model in models/per-d2mqn-*.postcard; do
    for scenario in static dynamic complex dynamic-robotis crowd; do
      eval_one "$model" "$scenario" paper
    done
  done
  for model in models/turtlenav-general.postcard models/turtlenav-taught.postcard \
    models/turtlenav-taught-oracle.postcard; do
    [[ -f $model ]] || continue
    for scan in paper lds01 lds02; do
      for scenario in static dynamic complex dynamic-robotis crowd people people-invisible drawn general; do
        eval_one "$model" "$scenario" "$scan"
      done
    done
  done
} | tee "${EVAL_JSONL:-/dev/null}" | python3 -c '
import json, sys
from pathlib import Path

SENSORS = {0: "paper", 360: "lds01", 460: "lds02"}
print("| model | scenario | sensor | collision-free % | goals/episode | completed % (N) | stalled % |")
print("|---|---|---|---|---|---|---|")
for line in sys.stdin:
    r = json.loads(line)
    model = Path(r["model"]).name
    trained = model.removesuffix(".postcard").removeprefix("per-d2mqn-")
    trained = trained.removesuffix("-history")  # the state-with-motion variant of the same world
    mark = " (trained)" if trained == r["scenario"] else ""
    print("| %s | %s%s | %s | %.1f | %.2f | %.1f (%d) | %.1f |" % (
        model, r["scenario"], mark, SENSORS.get(r["scan"]["beams"], "other"),
        100 * r["success_rate"], r["goals_per_episode"],
        100 * r["completion_rate"], r["completion_goals"], 100 * r["stall_rate"]))
'
