"""The open floor's detour: every scripted controller and every model on the same episodes.

Reads `sim-host baseline --json` rows (a JSON array of sim_host::baseline::BaselineReport) and
`trainer-host eval --json` lines (trainer_host::eval::EvalReport), all in the `open` world; prints
one Markdown row each: collision-free %, goals per episode, steps per goal, the detour (steps to
the goals reached over a straight drive's steps, docs/SPEC.md section 7) and stalled %.

    python3 docs/results/baselines/open_floor.py open-floor-seed-1000.json \
        open-floor-models-seed-1000.jsonl [--csv open-floor-seed-1000.csv] > open-floor.md

The CSV has one row per controller or model: name, success_rate, goals_per_episode,
steps_per_goal, detour, stall_rate (rates as fractions; empty where no goal was reached).
"""

import argparse
import csv
import json
import sys

COLUMNS = ["name", "success_rate", "goals_per_episode", "steps_per_goal", "detour", "stall_rate"]


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("baselines", help="sim-host baseline --json file")
    p.add_argument("models", nargs="*", help="trainer-host eval --json lines")
    p.add_argument("--csv", help="also write the rows as CSV")
    a = p.parse_args()
    rows = [dict(r, name=r["label"]) for r in json.load(open(a.baselines))]
    for path in a.models:
        rows += [dict(r, name=r["model"]) for r in map(json.loads, open(path))]
    for r in rows:
        if r["scenario"] != "open":
            sys.exit(f"{r['name']}: scenario {r['scenario']}, not open")
    out = sys.stdout
    out.write("| controller or model | collision-free % | goals/episode | steps/goal | detour | "
              "stalled % |\n|---|---|---|---|---|---|\n")
    fmt = lambda v, f: "-" if v is None else f.format(v)
    for r in rows:
        out.write(f"| {r['name']} | {100 * r['success_rate']:.0f} | {r['goals_per_episode']:.2f} | "
                  f"{fmt(r['steps_per_goal'], '{:.1f}')} | {fmt(r['detour'], '{:.2f}')} | "
                  f"{100 * r['stall_rate']:.0f} |\n")
    if a.csv:
        with open(a.csv, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(COLUMNS)
            for r in rows:
                w.writerow(["" if r[c] is None else r[c] for c in COLUMNS])


if __name__ == "__main__":
    main()
