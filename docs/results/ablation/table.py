#!/usr/bin/env python3
"""The ablation table from run.sh's runs: `python3 table.py [RUNS_DIR] [NAME ...]`.

RUNS_DIR (default runs/ablation) holds NAME/flags.txt and NAME/SCENARIO-sSEED/eval.txt. One row
per NAME (in the order given, else sorted), one column group per scenario: greedy int8
collision-free %, goals per episode, completed % and stalled % (mean +- std over seeds)."""
import re
import sys
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from seedstats import pm  # noqa: E402  (docs/results/seedstats.py)

root = Path(sys.argv[1] if len(sys.argv) > 1 else "runs/ablation")
names = sys.argv[2:] or sorted(p.name for p in root.iterdir() if (p / "flags.txt").exists())
FIELDS = {
    "success": r"success_rate ([\d.]+)%",
    "goals": r"goals/episode ([\d.]+)",
    "completed": r"completed\(>=\d+\) ([\d.]+)%",
    "stalled": r"stalled ([\d.]+)%",
}


cells = defaultdict(lambda: defaultdict(list))
scenarios = []
for name in names:
    for run in sorted((root / name).glob("*-s*/eval.txt")):
        scenario = run.parent.name.rsplit("-s", 1)[0]
        if scenario not in scenarios:
            scenarios.append(scenario)
        line = next(l for l in run.read_text().splitlines() if l.startswith("eval/int8"))
        for key, pattern in FIELDS.items():
            cells[(name, scenario)][key].append(float(re.search(pattern, line).group(1)))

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
