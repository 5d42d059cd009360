"""The development runs' figures as one Markdown table: a row per run, a cell per world
(collision-free % / goals per episode / stalled %), read from `trainer-host eval --json` lines.

    python3 docs/results/imitation/table.py selection-generalist.jsonl selection-g1.jsonl ...
"""
import json
import sys
from pathlib import Path

runs = [(Path(f).stem.removeprefix("selection-"), [json.loads(l) for l in open(f) if l.strip()])
        for f in sys.argv[1:]]
worlds = list(dict.fromkeys(r["scenario"] for _, rows in runs for r in rows))
print("| run | " + " | ".join(worlds) + " |")
print("|---|" + "---|" * len(worlds))
for name, rows in runs:
    by = {r["scenario"]: r for r in rows}
    cells = [f"{100 * by[w]['success_rate']:.0f} / {by[w]['goals_per_episode']:.2f} / "
             f"{100 * by[w]['stall_rate']:.0f}" if w in by else "" for w in worlds]
    print(f"| {name} | " + " | ".join(cells) + " |")
