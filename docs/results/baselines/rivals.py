"""A learned policy against every scripted controller on the same episodes.

Reads `sim-host baseline --json` rows (a JSON array of sim_host::baseline::BaselineReport) and
`trainer-host eval --json` lines (one trainer_host::eval::EvalReport a line) of the same seed and
episodes; prints, per world, the policy's figures, each scan-only rival's (the reactive controller
at every margin, DWB in the learner's envelope) and whether the policy is at least as good on
both axes at once (collision-free share and goals per episode), with DWB in the Burger's
envelope and the oracle beside them. Both inputs use the same field names (the flattened
sim_host::rollout::Figures), which is all this reads.

    python3 docs/results/baselines/rivals.py every-builtin-seed-1000.json generalist-seed-1000.jsonl \
        [--csv rivals-seed-1000.csv] > rivals-seed-1000.md

The CSV has one row per world and rival: world, rival, rival_success_rate, rival_goals_per_episode,
policy_success_rate, policy_goals_per_episode, policy_stall_rate, beats_both (0/1).
"""

import argparse
import csv
import json
import sys


def scan_only(row):
    kind = row["controller"]["kind"]
    return kind == "reactive" or (kind == "dwb" and row["controller"]["envelope"] == "learner")


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("baselines", help="sim-host baseline --json file")
    p.add_argument("policy", help="trainer-host eval --json lines")
    p.add_argument("--csv", help="also write the comparison as CSV")
    a = p.parse_args()
    rows = json.load(open(a.baselines))
    policy = {}
    for line in open(a.policy):
        if line.strip():
            r = json.loads(line)
            policy[r["scenario"]] = r
    worlds = [w for w in dict.fromkeys(r["scenario"] for r in rows) if w in policy]
    seeds = {r["seed"] for r in rows} | {r["seed"] for r in policy.values()}
    if len(seeds) != 1:
        sys.exit(f"the inputs are not the same episodes: seeds {sorted(seeds)}")
    model = next(iter(policy.values()))["model"]
    print(f"Seed {seeds.pop()}, {rows[0]['episodes']} episodes; policy: `{model}` (greedy int8).")
    print("Cells: collision-free % / goals per episode / stalled %; `yes`: the policy is at least")
    print("the rival's on both axes at once.\n")
    print("| world | policy | rival (scan only) | rival | policy >= on both | oracle | DWB, Burger's envelope |")
    print("|---|---|---|---|---|---|---|")
    out = []
    cell = lambda r: (f"{100 * r['success_rate']:.0f} / {r['goals_per_episode']:.2f} / "
                      f"{100 * r['stall_rate']:.0f}")
    for w in worlds:
        pol = policy[w]
        oracle = next((r for r in rows if r["scenario"] == w and r["controller"]["kind"] == "oracle"), None)
        burger = next((r for r in rows if r["scenario"] == w and r["controller"]["kind"] == "dwb"
                       and r["controller"]["envelope"] == "burger"), None)
        for i, r in enumerate(x for x in rows if x["scenario"] == w and scan_only(x)):
            beats = (pol["success_rate"] >= r["success_rate"]
                     and pol["goals_per_episode"] >= r["goals_per_episode"])
            out.append([w, r["label"], r["success_rate"], r["goals_per_episode"],
                        pol["success_rate"], pol["goals_per_episode"], pol["stall_rate"], int(beats)])
            print(f"| {w if i == 0 else ''} | {cell(pol) if i == 0 else ''} | {r['label']} | {cell(r)} | "
                  f"{'yes' if beats else 'no'} | {cell(oracle) if i == 0 and oracle else ''} | "
                  f"{cell(burger) if i == 0 and burger else ''} |")
    beaten = sum(row[-1] for row in out)
    print(f"\nThe policy is at least every rival's on both axes in {beaten} of {len(out)} pairs.")
    if a.csv:
        with open(a.csv, "w", newline="") as f:
            wr = csv.writer(f)
            wr.writerow(["world", "rival", "rival_success_rate", "rival_goals_per_episode",
                         "policy_success_rate", "policy_goals_per_episode", "policy_stall_rate",
                         "beats_both"])
            wr.writerows(out)


if __name__ == "__main__":
    main()
