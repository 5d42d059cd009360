#!/usr/bin/env python3
"""Recomputes report.md's training and greedy-evaluation tables from episodes.csv and runs.csv
(standard library only) and fails on any cell that differs: `python3 check_report.py [DIR]`."""
import csv
import re
import sys
from collections import defaultdict
from pathlib import Path

from seedstats import pm

d = Path(sys.argv[1] if len(sys.argv) > 1 else Path(__file__).parent)
report = (d / "report.md").read_text()

eps = defaultdict(list)
for r in csv.DictReader(open(d / "episodes.csv")):
    if r["transfer_from"] == "":
        eps[(r["scenario"], r["algo"], r["seed"])].append(r)
runs = {(r["scenario"], r["algo"], r["seed"]): r
        for r in csv.DictReader(open(d / "runs.csv")) if r["transfer_from"] == ""}

cells = defaultdict(lambda: defaultdict(list))
for (sc, algo, seed), rows in eps.items():
    n = len(rows)
    c = cells[(sc, algo)]
    c["success"].append(100 * sum(r["train/collision"] == "0" for r in rows) / n)
    goals = [int(r["train/goals"]) for r in rows]
    c["goals"].append(sum(goals) / n)
    g = sum(x for x in goals if x > 0)
    st = sum(int(r["train/steps"]) for r in rows if int(r["train/goals"]) > 0)
    c["steps"].append(st / g if g else None)
    c["reward"].append(sum(float(r["train/reward"]) for r in rows) / n)
    last = rows[-min(100, n):]
    c["last"].append(sum(float(r["train/reward"]) for r in last) / len(last))
    run = runs[(sc, algo, seed)]
    c["int8"].append(100 * float(run["eval_int8/success_rate"]))
    c["f32"].append(100 * float(run["eval_f32/success_rate"]))
    c["int8_goals"].append(float(run["eval_int8/goals_per_episode"]))
    # The completed/stalled columns (docs/SPEC.md section 13), in reports made since they exist.
    for key in ("completion_rate", "stall_rate"):
        value = run.get(f"eval_int8/{key}") or ""
        c[key].append(100 * float(value) if value else None)

bad = 0
checked = 0
for (sc, algo), c in sorted(cells.items()):
    section = report.split(f"## Scenario `{sc}`")[1].split("\n## ")[0]
    train = re.search(rf"^\| {re.escape(algo)} \| (\d+) \| (.*)$", section, re.M)
    cols = [x.strip() for x in train.group(2).split("|")]
    expect = {0: pm(c["success"], 1), 2: pm(c["steps"], 1).split(" (")[0],
              6: pm(c["goals"], 2), 7: pm(c["reward"], 0), 8: pm(c["last"], 0)}
    evals = re.findall(rf"^\| {re.escape(algo)} \| (.*)$", section, re.M)[1]
    ecols = [x.strip() for x in evals.split("|")]
    eexpect = {0: pm(c["int8"], 1), 1: pm(c["f32"], 1), 3: pm(c["int8_goals"], 2)}
    if any(v is not None for v in c["completion_rate"]):
        eexpect[8] = pm(c["completion_rate"], 1)
        eexpect[9] = pm(c["stall_rate"], 1)
    for got, exp, what in [(cols, expect, "training"), (ecols, eexpect, "greedy")]:
        for i, v in exp.items():
            checked += 1
            if got[i].split(" (")[0] != v:
                bad += 1
                print(f"MISMATCH {sc} {algo} {what} column {i}: report {got[i]!r}, csv {v!r}")
print(f"{checked} cells checked, {bad} mismatches, {len(eps)} runs")
sys.exit(1 if bad else 0)
