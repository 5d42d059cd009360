#!/usr/bin/env python3
"""The ablation table from run.sh's runs: `python3 table.py [RUNS_DIR] [NAME ...]`.

RUNS_DIR (default runs/ablation) holds NAME/flags.txt and NAME/runs.csv (`trainer-host compare`'s
one row per run; schema: trainer_host::compare::tables::RunRecord). One row per NAME (in the order
given, else sorted), one column group per scenario: greedy int8 collision-free %, goals per
episode, completed % and stalled % (mean +- std over seeds)."""
import csv
import sys
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from seedstats import pm  # noqa: E402  (docs/results/seedstats.py)

root = Path(sys.argv[1] if len(sys.argv) > 1 else "runs/ablation")
names = sys.argv[2:] or sorted(p.name for p in root.iterdir() if (p / "flags.txt").exists())
# Table column -> runs.csv column; rates are shares, shown as percent.
FIELDS = {
    "success": ("eval_int8/success_rate", 100),
    "goals": ("eval_int8/goals_per_episode", 1),
    "completed": ("eval_int8/completion_rate", 100),
    "stalled": ("eval_int8/stall_rate", 100),
}

cells = defaultdict(lambda: defaultdict(list))
scenarios = []
for name in names:
    with open(root / name / "runs.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f) if not r["transfer_from"]]
    for row in sorted(rows, key=lambda r: (r["scenario"], int(r["seed"]))):
        scenario = row["scenario"]
        if scenario not in scenarios:
            scenarios.append(scenario)
        for key, (column, scale) in FIELDS.items():
            cells[(name, scenario)][key].append(scale * float(row[column]))

order = ["dynamic-robotis", "crowd", "dynamic", "static", "complex"]
scenarios.sort(key=lambda s: order.index(s) if s in order else len(order))
for scenario in scenarios:
    print(f"\n### `{scenario}`\n")
    print("| run | flags | seeds | collision-free % | goals/episode | completed % | stalled % |")
    print("|---|---|---|---|---|---|---|")
    for name in names:
        c = cells.get((name, scenario))
        if not c:
            continue
        flags = (root / name / "flags.txt").read_text().strip() or "(paper defaults)"
        print(f"| {name} | `{flags}` | {len(c['success'])} | {pm(c['success'], 1)} | "
              f"{pm(c['goals'], 2)} | {pm(c['completed'], 1)} | {pm(c['stalled'], 1)} |")
