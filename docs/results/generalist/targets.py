#!/usr/bin/env python3
"""The generalist against its targets, from the eval reports `models/evaluate.sh` keeps
(`EVAL_JSONL=FILE models/evaluate.sh`; schema trainer_host::eval::EvalReport, one per line):

    python3 docs/results/generalist/targets.py FILE [--json OUT]

Per target world (greedy int8, 100 episodes of eval seed 1000): collision-free % and goals per
episode against the floor, against the world's specialist (within 3 points and 0.3 goals, or
better), stalled <= 5%, all with the paper's sensor; and the LDS-02 figure within 3 points of the
paper-sensor one. Prints a Markdown table; `--json OUT` writes the same as
`[{"scenario", "check", "target", "figure", "met"}]`.
"""
import argparse
import json
from pathlib import Path

FLOORS = {  # scenario: (collision-free %, goals per episode)
    "static": (98, 7), "complex": (90, 5), "dynamic-robotis": (95, 5), "crowd": (90, 4),
    "people": (95, 4),
}
SPECIALIST = {"static": "per-d2mqn-static", "complex": "per-d2mqn-complex",
              "dynamic-robotis": "per-d2mqn-dynamic-robotis", "crowd": "per-d2mqn-crowd"}
SENSORS = {0: "paper", 360: "lds01", 460: "lds02"}


def main():
    p = argparse.ArgumentParser()
    p.add_argument("reports")
    p.add_argument("--json")
    a = p.parse_args()
    figures = {}
    for line in Path(a.reports).read_text().splitlines():
        if line.strip():
            r = json.loads(line)
            key = (Path(r["model"]).stem, r["scenario"], SENSORS.get(r["scan"]["beams"], "other"))
            figures[key] = (100 * r["success_rate"], r["goals_per_episode"], 100 * r["stall_rate"])
    checks = []
    def check(scenario, what, target, figure, met):
        checks.append(dict(scenario=scenario, check=what, target=target, figure=figure, met=met))
    for world, (floor_ok, floor_goals) in FLOORS.items():
        ok, goals, stalled = figures[("turtlenav-general", world, "paper")]
        check(world, "collision-free %", f">= {floor_ok}", round(ok, 1), ok >= floor_ok)
        check(world, "goals/episode", f">= {floor_goals}", round(goals, 2), goals >= floor_goals)
        check(world, "stalled %", "<= 5", round(stalled, 1), stalled <= 5)
        if world in SPECIALIST:
            s_ok, s_goals, _ = figures[(SPECIALIST[world], world, "paper")]
            check(world, f"collision-free % vs {SPECIALIST[world]}", f">= {s_ok - 3:.1f}",
                  round(ok, 1), ok >= s_ok - 3)
            check(world, f"goals vs {SPECIALIST[world]}", f">= {s_goals - 0.3:.2f}",
                  round(goals, 2), goals >= s_goals - 0.3)
        l_ok = figures[("turtlenav-general", world, "lds02")][0]
        check(world, "LDS-02 collision-free % vs paper sensor", f">= {ok - 3:.1f}", round(l_ok, 1),
              l_ok >= ok - 3)
    print("| world | check | target | figure | met |")
    print("|---|---|---|---|---|")
    for c in checks:
        print(f"| {c['scenario']} | {c['check']} | {c['target']} | {c['figure']} | "
              f"{'yes' if c['met'] else '**no**'} |")
    met = sum(c["met"] for c in checks)
    print(f"\n{met} of {len(checks)} checks met")
    if a.json:
        Path(a.json).write_text(json.dumps(checks, indent=2) + "\n")


if __name__ == "__main__":
    main()
